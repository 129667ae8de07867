//! The `tacflow` command line. Thin by design: arguments, a validated config, then `run()`.
//! Every subcommand lives in its own module.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod annotate;
mod annotate_source;
mod args;
mod backend;
mod bench;
mod bench_frames;
mod calibrate_depth;
mod depth;
mod features;
mod live;
mod output;
#[cfg(feature = "sim")]
mod place;
mod record;
#[cfg(feature = "sim")]
mod reproduce;
mod samples;
mod signals;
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
    /// Calibrate shape from shading from a reference frame and presses of a ball of known size.
    CalibrateDepth(calibrate_depth::CalibrateDepthArgs),
    /// Height maps (16-bit PNG, .npy) of frames from a depth calibration.
    Depth(depth::DepthArgs),
    /// Simulate one stable-placing trial (physics, sensors, controller in the loop).
    #[cfg(feature = "sim")]
    Place(place::PlaceArgs),
    /// Run the paper's Table I or II in the simulator, beside the paper's figures.
    #[cfg(feature = "sim")]
    Reproduce(reproduce::ReproduceArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = signals::install() {
        eprintln!("tacflow: error: {e:#}");
        return ExitCode::from(1);
    }
    let result = match cli.command {
        Command::Annotate(a) => annotate::run(a),
        Command::Features(a) => features::run(a),
        Command::Live(a) => live::run(a),
        Command::Record(a) => record::run(a),
        Command::Synth(a) => synth::run(a),
        Command::CalibrateDepth(a) => calibrate_depth::run(a),
        Command::Depth(a) => depth::run(a),
        Command::Bench(a) => bench::run(a),
        #[cfg(feature = "sim")]
        Command::Place(a) => place::run(a),
        #[cfg(feature = "sim")]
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
            eprintln!("tacflow: error: {}", tacflow_run::error_chain(e.as_ref()));
            ExitCode::from(1)
        }
    }
}
