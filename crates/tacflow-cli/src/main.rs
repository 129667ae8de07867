//! The `tacflow` command line. Thin by design: arguments, a validated config, then `run()`.
//! Every subcommand lives in its own module.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod annotate;
mod annotate_source;
mod args;
mod bench;
mod bench_frames;
mod features;
mod live;
mod output;
mod place;
mod record;
mod reproduce;
mod samples;
mod synth;

/// Marker tracking and Curl/Diff features for GelSight-style tactile sensors.
#[derive(Debug, Parser)]
#[command(name = "tacflow", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Draw displacement arrows, Curl, Divergence (and Diff for two sensors) onto frames.
    Annotate(annotate::AnnotateArgs),
    /// Print one JSON object of tactile features per frame.
    Features(features::FeaturesArgs),
    /// Features of one or two sensors (cameras, or recordings standing in) as JSON lines as the
    /// frames come; two sensors are paired by capture time and give Diff.
    Live(live::LiveArgs),
    /// Record a camera (or any source) to an MJPEG AVI plus its timestamps; JPEG bytes are
    /// copied unchanged.
    Record(record::RecordArgs),
    /// Measure frames/s and per-frame latency, headless.
    Bench(bench::BenchArgs),
    /// Write the synthetic sample sequence (frames and ground truth) to a folder.
    Synth(synth::SynthArgs),
    /// Simulate one stable-placing trial (physics, sensors, controller in the loop).
    Place(place::PlaceArgs),
    /// Run the paper's Table I or II in the simulator, beside the paper's figures.
    Reproduce(reproduce::ReproduceArgs),
}

/// Builds a tracker from the reference frame read from `reference_name` (a file, or a phrase
/// like "the first frame of DIR") and tells the user on stderr when `--backend auto` fell back
/// to the CPU. A GPU failure is reported as a backend problem, not as one of the reference file.
pub fn open_tracker(
    reference: &tacflow::RgbImage,
    reference_name: &str,
    config: &tacflow::TrackerConfig,
) -> anyhow::Result<tacflow::MarkerTracker> {
    if config.backend != tacflow::BackendChoice::Cpu {
        prepare_gpu_environment();
    }
    let tracker = tacflow_run::open_tracker(reference, reference_name, config)?;
    if let Some(notice) = tracker.backend_notice() {
        eprintln!("tacflow: notice: {notice}");
    }
    Ok(tracker)
}

/// Prepares the process environment before a GPU adapter is opened: when `XDG_RUNTIME_DIR` is
/// unset (a container, a cron job, `sudo`), Mesa's Vulkan drivers try Wayland and print
/// "XDG_RUNTIME_DIR is invalid or not set" twice. A private folder (mode 0700, owned by this
/// user, under the temp folder) is named instead; nothing is written into it. Runs before any
/// other thread exists (the commands call it before they start their work).
pub fn prepare_gpu_environment() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
        if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir()) {
            return;
        }
        // The owner of this process's /proc entry is its user: no libc call needed.
        let Ok(uid) = std::fs::metadata("/proc/self").map(|m| m.uid()) else {
            return;
        };
        let dir = std::env::temp_dir().join(format!("tacflow-runtime-{uid}"));
        let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
        // Use it only when it is a real folder of ours that nobody else can enter.
        let ok = std::fs::symlink_metadata(&dir)
            .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o077 == 0);
        if ok {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Annotate(a) => annotate::run(a),
        Command::Features(a) => features::run(a),
        Command::Live(a) => live::run(a),
        Command::Record(a) => record::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Place(a) => place::run(a),
        Command::Reproduce(a) => reproduce::run(a),
    };
    match result {
        Ok(code) => code,
        // A closed pipe (`tacflow features ... | head`) is the reader's choice, not an error.
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("tacflow: error: {e:#}");
            ExitCode::from(1)
        }
    }
}
