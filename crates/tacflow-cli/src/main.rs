//! The `tacflow` command line. Thin by design: arguments, a validated config, then `run()`.
//! Every subcommand lives in its own module.
#![warn(missing_docs)]

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

mod annotate;
mod annotate_source;
mod bench;
mod bench_frames;
mod features;
mod live;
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

/// The backend flag shared by every command that processes frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// The CPU twins.
    #[default]
    Cpu,
    /// WGSL compute shaders on a wgpu adapter (WGPU_BACKEND, WGPU_ADAPTER_NAME pick it); fails
    /// without one.
    Gpu,
    /// The GPU when an adapter opens, else the CPU with a notice on stderr.
    Auto,
}

impl BackendArg {
    /// The library's backend choice.
    pub fn choice(self) -> tacflow::BackendChoice {
        match self {
            BackendArg::Cpu => tacflow::BackendChoice::Cpu,
            BackendArg::Gpu => tacflow::BackendChoice::Gpu,
            BackendArg::Auto => tacflow::BackendChoice::Auto,
        }
    }
}

/// Builds a tracker and tells the user on stderr when `--backend auto` fell back to the CPU.
pub fn open_tracker(
    reference: &tacflow::RgbImage,
    config: &tacflow::TrackerConfig,
) -> tacflow::Result<tacflow::MarkerTracker> {
    let tracker = tacflow::MarkerTracker::from_image(reference, config)?;
    if let Some(notice) = tracker.backend_notice() {
        eprintln!("tacflow: notice: {notice}");
    }
    Ok(tracker)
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
