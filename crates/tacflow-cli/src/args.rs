//! The flags that several subcommands share, declared once and flattened into each
//! (`#[command(flatten)]`), and the values they map to in the run layer.

use anyhow::Result;
use clap::{Args, ValueEnum};
use tacflow::SensorScale;
use tacflow_io::{DctScale, Preset};
use tacflow_run::{ScaleSpec, SourceSpec};

/// The backend flag of every command that processes frames.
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

/// How frames are tracked: `--backend`, `--no-tracking`.
#[derive(Clone, Copy, Debug, Default, Args)]
pub struct TrackArgs {
    /// Match every frame against the reference alone instead of tracking the sequence.
    #[arg(long)]
    pub no_tracking: bool,
    /// Where the stages run.
    #[arg(long, value_enum, default_value_t)]
    pub backend: BackendArg,
}

impl TrackArgs {
    /// The trackers' configuration. Prepares the process for a GPU adapter first when one
    /// may be opened ([`crate::backend::prepare_gpu_environment`]).
    pub fn config(&self) -> tacflow::TrackerConfig {
        if self.backend != BackendArg::Cpu {
            crate::backend::prepare_gpu_environment();
        }
        tacflow::TrackerConfig {
            backend: self.backend.choice(),
            track_sequence: !self.no_tracking,
            ..tacflow::TrackerConfig::default()
        }
    }
}

/// How frames are decoded and paced: `--dct-scale`, `--preset`, `--realtime`.
#[derive(Clone, Debug, Default, Args)]
pub struct DecodeArgs {
    /// JPEG DCT scale (1, 1/2, 1/4, 1/8); other images are box-averaged by the same factor.
    #[arg(long, default_value = "1", value_parser = parse_scale, conflicts_with = "preset")]
    pub dct_scale: DctScale,
    /// Decode every source as this camera preset does (`gelsight-mini`: 1/8 DCT scale and the
    /// gel border cropped), e.g. to replay a full-size recording as the camera would be read.
    /// A camera named by a preset uses it anyway.
    #[arg(long, value_parser = parse_preset)]
    pub preset: Option<Preset>,
    /// Replay recordings and video files at their recorded rate instead of as fast as possible.
    #[arg(long)]
    pub realtime: bool,
    /// The image topic of an MCAP recording (a `sensor_msgs/msg/CompressedImage` or `Image`
    /// topic); needed when the file has more than one.
    #[arg(long)]
    pub topic: Option<String>,
}

impl DecodeArgs {
    /// A source spec of `inputs` decoded and paced as these flags say.
    pub fn spec(&self, inputs: Vec<tacflow_io::SourceArg>) -> SourceSpec {
        SourceSpec {
            dct_scale: self.dct_scale,
            preset: self.preset.clone(),
            realtime: self.realtime,
            topic: self.topic.clone(),
            ..SourceSpec::new(inputs)
        }
    }
}

/// A DCT scale by its fraction.
pub fn parse_scale(s: &str) -> std::result::Result<DctScale, String> {
    DctScale::parse(s).ok_or_else(|| format!("{s:?}: expected 1, 1/2, 1/4 or 1/8"))
}

/// A preset by name (see [`tacflow_io::presets`]).
pub fn parse_preset(s: &str) -> std::result::Result<Preset, String> {
    tacflow_io::preset(s).map_err(|e| e.to_string())
}

/// `WIDTHxHEIGHT`, px, both above 0.
pub fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT"))?;
    match (w.parse::<u32>(), h.parse::<u32>()) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(format!("{s:?}: expected WIDTHxHEIGHT in px")),
    }
}

/// A sensor whose gel size is known.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SensorArg {
    /// GelSight Mini: 18.6 mm of gel across the frame's width (0.058 mm/px at 320 px).
    GelsightMini,
}

impl SensorArg {
    fn preset_name(self) -> &'static str {
        match self {
            SensorArg::GelsightMini => "gelsight-mini",
        }
    }
}

/// The scale flags shared by `features` and `annotate`: `--mm-per-px`, `--sensor`.
#[derive(Clone, Debug, Default, Args)]
pub struct ScaleArgs {
    /// Gel mm per frame px: adds `mean_displacement_mm` (and `diff_mm`, `displacement_mm`) to
    /// the output.
    #[arg(long, value_name = "MM", conflicts_with = "sensor")]
    pub mm_per_px: Option<f64>,
    /// The sensor, for its mm per px at the reference's width (gelsight-mini: 18.6 mm over
    /// the frame width).
    #[arg(long, value_enum)]
    pub sensor: Option<SensorArg>,
}

impl ScaleArgs {
    /// Checks `--mm-per-px` before any frame is read.
    pub fn validate(&self) -> Result<()> {
        if let Some(v) = self.mm_per_px {
            SensorScale::new(v).map_err(|e| anyhow::anyhow!("--mm-per-px: {e}"))?;
        }
        Ok(())
    }

    /// The run layer's scale of these flags.
    pub fn spec(&self) -> ScaleSpec {
        match (self.mm_per_px, self.sensor) {
            (Some(v), _) => ScaleSpec::MmPerPx(v),
            (None, Some(s)) => ScaleSpec::Sensor(s.preset_name()),
            (None, None) => ScaleSpec::None,
        }
    }

    /// The scale for frames `frame_width_px` wide, when one was given.
    pub fn scale(&self, frame_width_px: u32) -> Result<Option<SensorScale>> {
        Ok(self.spec().scale(frame_width_px)?)
    }
}
