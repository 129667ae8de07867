//! [`SourceSpec`]: what a run reads and how its frames are decoded, validated once and opened
//! the same way by every face.

use std::path::PathBuf;

use tacflow_io::{
    DctScale, DecodeOptions, IoError, OpenOptions, Pace, Preset, RawSource, SharedSource, Source,
    SourceArg, StdinFormat,
};

use crate::error::{Result, RunError};

/// Where the frames of a run come from, and how they are decoded.
///
/// Sources: image files, folders (natural order) and `*` patterns, which together form one
/// sequence; a video, raw MJPEG stream, recording or `-` (stdin), each a sequence of its own;
/// or a camera ([`SourceArg::Camera`]). A [`Preset`] decodes every source as its camera does
/// (its DCT scale and crop) and sets a camera's capture format; without one, `dct_scale`
/// shrinks JPEG frames in the DCT and other frames by box averaging by the same factor.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceSpec {
    /// What to read, in order.
    pub inputs: Vec<SourceArg>,
    /// JPEG DCT scale (other images are box-averaged by the same factor); ignored under a
    /// preset, which sets its own (a scale other than 1 beside a preset is refused).
    pub dct_scale: DctScale,
    /// A camera preset whose decoding (scale and crop) and capture format apply.
    pub preset: Option<Preset>,
    /// stdin carries raw RGB8 frames of this width and height, px (else JPEG images).
    pub stdin_rgb: Option<(u32, u32)>,
    /// Replay recordings and video files at their recorded rate.
    pub realtime: bool,
    /// A file left out of folders and patterns (the reference frame).
    pub exclude: Option<PathBuf>,
    /// Keep each JPEG frame's bytes on the decoded frame (for recording them unchanged).
    pub keep_jpeg: bool,
    /// The image topic of an MCAP recording (`None`: its only one).
    pub topic: Option<String>,
}

impl SourceSpec {
    /// The sources `inputs`, decoded at full size.
    pub fn new(inputs: Vec<SourceArg>) -> Self {
        Self {
            inputs,
            ..Self::default()
        }
    }

    /// File sources (images, videos, recordings, `-`), one argument each.
    pub fn paths(paths: impl IntoIterator<Item = PathBuf>) -> Self {
        Self::new(paths.into_iter().map(SourceArg::Path).collect())
    }

    /// A face's sources: `paths` (files, folders, patterns, `-`) or one `camera` (a device, a
    /// `/dev/v4l/by-id` name or part of one, a preset), never both and never neither.
    pub fn paths_or_camera(paths: Vec<PathBuf>, camera: Option<String>) -> Result<Self> {
        match (camera, paths.is_empty()) {
            (Some(_), false) => Err(RunError::Spec(
                "give either paths or a camera, not both".into(),
            )),
            (Some(c), true) => Ok(Self::new(vec![SourceArg::Camera(c)])),
            (None, true) => Err(RunError::Spec("no path given".into())),
            (None, false) => Ok(Self::paths(paths)),
        }
    }

    /// One camera-style value ([`SourceArg::camera_or_path`]: an existing file or folder
    /// stands in for the camera).
    pub fn camera(spec: &str) -> Self {
        Self::new(vec![SourceArg::camera_or_path(spec)])
    }

    /// Checks what can be checked before anything is opened: some source, a DCT scale beside
    /// a preset, a zero stdin size.
    pub fn validate(&self) -> Result<()> {
        if self.inputs.is_empty() {
            return Err(RunError::Spec("no source given".into()));
        }
        if let (Some(p), true) = (&self.preset, self.dct_scale != DctScale::Full) {
            return Err(RunError::Spec(format!(
                "a DCT scale and the preset {} exclude each other (the preset sets the scale)",
                p.name
            )));
        }
        if let Some((w, h)) = self.stdin_rgb {
            if w == 0 || h == 0 {
                return Err(RunError::Spec(format!(
                    "raw RGB stdin frames of {w}x{h} px: both sides must be > 0"
                )));
            }
        }
        Ok(())
    }

    /// Checks that every path is there (a pattern or `-` aside) before anything is read: for a
    /// face that refuses a missing file at once (`tacflow.open`). A run checks each file as it
    /// comes to it instead, so that the frames before a missing one are still processed.
    pub fn check_paths_exist(&self) -> Result<()> {
        for input in &self.inputs {
            if let SourceArg::Path(p) = input {
                if p.as_os_str() != "-" && !tacflow_io::files::is_pattern(p) && !p.exists() {
                    return Err(IoError::Read {
                        path: p.clone(),
                        source: std::io::Error::new(
                            std::io::ErrorKind::NotFound,
                            "no such file or folder",
                        ),
                    }
                    .into());
                }
            }
        }
        Ok(())
    }

    /// How frames are decoded: the preset's scale and crop, else the DCT scale.
    pub fn decode_options(&self) -> DecodeOptions {
        let base = match &self.preset {
            Some(p) => p.decode,
            None => DecodeOptions {
                scale: self.dct_scale,
                ..DecodeOptions::default()
            },
        };
        DecodeOptions {
            keep_jpeg: self.keep_jpeg,
            ..base
        }
    }

    /// The `tacflow-io` options of this spec.
    pub fn open_options(&self) -> OpenOptions {
        OpenOptions {
            decode: self.decode_options(),
            camera: self
                .preset
                .as_ref()
                .map(|p| p.request.clone())
                .unwrap_or_default(),
            exclude: self.exclude.clone(),
            topic: self.topic.clone(),
            pace: Pace::recorded_if(self.realtime),
            stdin: StdinFormat::rgb_or_jpeg(self.stdin_rgb),
        }
    }

    /// The raw reader of this spec (nothing decoded yet), the decode options its frames need
    /// (a camera preset's own), and a description for messages.
    pub fn open_raw(&self) -> Result<(Box<dyn RawSource>, DecodeOptions, String)> {
        self.validate()?;
        Ok(tacflow_io::open_raw(&self.inputs, &self.open_options())?)
    }

    /// Opens the source, decoding on [`tacflow_io::source::default_decode_workers`] threads.
    pub fn open(&self) -> Result<Source> {
        let (raw, decode, description) = self.open_raw()?;
        Ok(Source::spawn(raw, decode, description))
    }

    /// Opens the source decoding on `workers` threads (0: on the consumer's thread; a camera
    /// always has its one worker).
    pub fn open_with_workers(&self, workers: usize) -> Result<Source> {
        let (raw, decode, description) = self.open_raw()?;
        Ok(Source::spawn_with_workers(
            raw,
            decode,
            description,
            workers,
        ))
    }

    /// Opens the source for several consumer threads, each decoding what it takes.
    pub fn open_shared(&self) -> Result<SharedSource> {
        let (raw, decode, description) = self.open_raw()?;
        Ok(SharedSource::new(raw, decode, description)?)
    }

    /// Whether every input is an image file, folder or pattern (one sequence of stills).
    pub fn is_images(&self) -> bool {
        tacflow_io::image_paths(&self.inputs).is_some()
    }

    /// Whether the frames come as they are captured: a camera or stdin.
    pub fn is_live(&self) -> bool {
        self.inputs.iter().any(|a| match a {
            SourceArg::Path(p) => p.as_os_str() == "-",
            SourceArg::Camera(_) => true,
        })
    }

    /// The image files this spec lists, in the order they are read, when every input is an
    /// image file, folder or pattern; `None` otherwise.
    pub fn image_files(&self) -> Result<Option<Vec<PathBuf>>> {
        let Some(paths) = tacflow_io::image_paths(&self.inputs) else {
            return Ok(None);
        };
        Ok(Some(tacflow_io::files::expand_image_args(
            &paths,
            self.exclude.as_deref(),
        )?))
    }

    /// Replaces image folders and patterns by the files they list (natural order, the
    /// reference left out), so that the source knows its length; returns that length, or
    /// None (and changes nothing) when an input is not an image.
    pub fn list_images(&mut self) -> Result<Option<usize>> {
        let Some(files) = self.image_files()? else {
            return Ok(None);
        };
        let n = files.len();
        self.inputs = files.into_iter().map(SourceArg::Path).collect();
        Ok(Some(n))
    }

    /// The sequences of a run, each tracked from its own reference: image arguments together
    /// are one (each its own with `per_source`); each video, stream, recording or camera is
    /// one.
    pub fn sequences(&self, per_source: bool) -> Vec<SourceSpec> {
        let one_stream = self
            .inputs
            .iter()
            .any(|a| matches!(a, SourceArg::Camera(_)));
        if one_stream || (self.is_images() && !per_source) {
            return vec![self.clone()];
        }
        self.inputs
            .iter()
            .map(|a| SourceSpec {
                inputs: vec![a.clone()],
                ..self.clone()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dct_scale_beside_a_preset_is_refused_and_the_preset_decodes() {
        // stdin: a source that needs no file.
        let mut spec = SourceSpec::paths([PathBuf::from("-")]);
        spec.preset = Some(tacflow_io::gelsight_mini());
        assert_eq!(spec.decode_options(), tacflow_io::gelsight_mini().decode);
        assert!(spec.validate().is_ok());
        spec.dct_scale = DctScale::Half;
        assert!(matches!(spec.validate(), Err(RunError::Spec(_))));
    }

    #[test]
    fn images_form_one_sequence_and_videos_one_each() {
        let spec = SourceSpec::paths(["a.png", "b.png"].map(PathBuf::from));
        assert_eq!(spec.sequences(false).len(), 1);
        assert_eq!(spec.sequences(true).len(), 2);
        let spec = SourceSpec::paths(["a.avi", "b.avi"].map(PathBuf::from));
        assert_eq!(spec.sequences(false).len(), 2);
        assert!(SourceSpec::camera("video0").is_live());
        assert!(SourceSpec::paths([PathBuf::from("-")]).is_live());
    }

    #[test]
    fn nothing_to_read_and_a_zero_stdin_size_are_refused() {
        assert!(SourceSpec::default().validate().is_err());
        assert!(SourceSpec::paths_or_camera(Vec::new(), None).is_err());
        assert!(SourceSpec::paths_or_camera(vec!["a.avi".into()], Some("video0".into())).is_err());
        let missing = SourceSpec::paths([PathBuf::from("no-such-clip.avi")]).check_paths_exist();
        assert!(
            matches!(&missing, Err(RunError::Io(e)) if matches!(**e, IoError::Read { .. })),
            "{missing:?}"
        );
        // A pattern is listed when opened, not checked here.
        assert!(SourceSpec::paths([PathBuf::from("no-such-folder/*.png")])
            .check_paths_exist()
            .is_ok());
        let mut spec = SourceSpec::paths([PathBuf::from("-")]);
        spec.stdin_rgb = Some((0, 240));
        assert!(spec.validate().is_err());
    }
}
