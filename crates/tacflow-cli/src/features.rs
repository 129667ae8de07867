//! `tacflow features`: one JSON object (or CSV row) of tactile features per frame on stdout.
//! The flags become a [`RunConfig`]; the run layer (`tacflow-run`) does the rest.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use tacflow_io::SourceArg;
use tacflow_run::{Event, ReferenceSpec, RowFormat, RowOptions, RunConfig, RunError};

use crate::args::{DecodeArgs, ScaleArgs, TrackArgs};

#[derive(Debug, Args)]
pub struct FeaturesArgs {
    /// Reference (no-contact) frame; without it the first frame of the source is the reference
    /// (or the mean of the first --reference-frames). A reference inside a given folder or
    /// pattern is not also processed as a frame.
    #[arg(long, short)]
    reference: Option<PathBuf>,
    /// Average the first N frames of the source into the reference (without --reference).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    reference_frames: u32,
    /// Frames, in order: image files, folders (their PNG/JPEG files in natural order), `*`
    /// patterns, videos (.avi MJPEG natively; .mp4 and others through ffmpeg), raw MJPEG
    /// streams (.mjpeg), tacflow recordings, or `-` for stdin. Image arguments together form
    /// one sequence; each video, stream or recording is a sequence of its own (and with
    /// --per-source, each argument is), tracked from its own reference. Rows come sequence by
    /// sequence in argument order.
    #[arg(required_unless_present = "camera", conflicts_with = "camera")]
    frames: Vec<PathBuf>,
    /// Each SOURCE argument (a folder, a pattern, a video) is a sequence of its own, with its
    /// own reference (its first frame(s), or --reference) and its own tracking.
    #[arg(long)]
    per_source: bool,
    /// Parallel jobs (default: one per core). --jobs 1 does all the work, decoding included,
    /// on one thread. Several sequences are tracked N at a time, each job decoding its own
    /// frames; the frames of one sequence with --no-tracking are matched N at a time; one
    /// tracked sequence (each frame starts from the last) is tracked on one thread while N
    /// decode workers (at most 4) read ahead; a camera or stdin is one job. The output is the
    /// same as with --jobs 1, in the same order; only the timing fields (elapsed_ms, stage_ms,
    /// latency_ms, and an image file's timestamp_s, its read time) differ, as they do from run
    /// to run. Each job has its own tracker (with --backend gpu, its own GPU context).
    #[arg(long, short = 'j', value_parser = clap::value_parser!(u32).range(1..=1024))]
    jobs: Option<u32>,
    /// A V4L2 camera: /dev/videoN, videoN, a /dev/v4l/by-id name (or a unique part of one), or
    /// the preset `gelsight-mini` (`gelsight-mini=DEVICE` to name its device).
    #[arg(long)]
    camera: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    format: OutputFormat,
    /// stdin carries raw RGB8 frames of this size (WIDTHxHEIGHT) instead of JPEG images.
    #[arg(long, value_parser = crate::args::parse_size)]
    stdin_rgb: Option<(u32, u32)>,
    /// Add the per-marker list to every object.
    #[arg(long)]
    markers: bool,
    #[command(flatten)]
    decode: DecodeArgs,
    #[command(flatten)]
    track: TrackArgs,
    #[command(flatten)]
    scale: ScaleArgs,
}

/// How `features` writes its rows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputFormat {
    /// One JSON object per line.
    #[default]
    Json,
    /// CSV with a header row.
    Csv,
}

impl FeaturesArgs {
    /// The run these flags describe.
    fn config(&self) -> RunConfig {
        let inputs = match &self.camera {
            Some(c) => vec![SourceArg::Camera(c.clone())],
            None => self.frames.iter().cloned().map(SourceArg::Path).collect(),
        };
        let mut source = self.decode.spec(inputs);
        source.stdin_rgb = self.stdin_rgb;
        RunConfig {
            source,
            reference: match &self.reference {
                Some(p) => ReferenceSpec::File(p.clone()),
                None => ReferenceSpec::FirstFrames(self.reference_frames),
            },
            tracker: self.track.config(),
            scale: self.scale.spec(),
            rows: RowOptions {
                format: match self.format {
                    OutputFormat::Json => RowFormat::Json,
                    OutputFormat::Csv => RowFormat::Csv,
                },
                markers: self.markers,
            },
            jobs: match self.jobs {
                Some(n) => n as usize,
                None => std::thread::available_parallelism().map_or(1, |n| n.get()),
            },
            per_source: self.per_source,
        }
    }
}

pub fn run(a: FeaturesArgs) -> Result<ExitCode> {
    a.scale.validate()?;
    let config = a.config();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    tacflow_run::run(&config, &mut |e| {
        match e {
            Event::Row(r) => writeln!(out, "{r}"),
            Event::Note(n) => {
                eprintln!("tacflow: {n}");
                Ok(())
            }
            Event::Flush => out.flush(),
        }
        .map_err(RunError::Output)
    })?;
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}
