//! V4L2 cameras behind a small device trait, so that format negotiation and reconnection are
//! tested with a mock device; [`V4l2Opener`] is the real one (Linux, through `linuxvideo`).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::error::{IoError, Result};
use crate::source::{monotonic_s, Payload, RawFrame, RawItem, RawSource};

/// Pixel formats this crate decodes.
pub const MJPG: [u8; 4] = *b"MJPG";
/// YUYV 4:2:2.
pub const YUYV: [u8; 4] = *b"YUYV";

/// One format a device offers.
#[derive(Clone, Debug, PartialEq)]
pub struct FormatOffer {
    /// V4L2 fourcc.
    pub fourcc: [u8; 4],
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Frame rates it lists at this size, frames/s (empty when it lists none).
    pub fps: Vec<f64>,
}

impl std::fmt::Display for FormatOffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {}x{}",
            String::from_utf8_lossy(&self.fourcc),
            self.width,
            self.height
        )?;
        if !self.fps.is_empty() {
            let r: Vec<String> = self.fps.iter().map(|r| format!("{r:.4}")).collect();
            write!(f, " @ {} fps", r.join("/"))?;
        }
        Ok(())
    }
}

/// A captured buffer.
#[derive(Debug)]
pub struct Captured {
    /// The bytes (used part only).
    pub data: Vec<u8>,
    /// The driver's timestamp, s on the monotonic clock, when it gives one.
    pub driver_timestamp_s: Option<f64>,
    /// The driver flagged the buffer as corrupt.
    pub error_flag: bool,
}

/// An opened capture device.
pub trait CaptureDevice: Send {
    /// Every (format, size) it offers.
    fn offers(&mut self) -> std::io::Result<Vec<FormatOffer>>;
    /// Starts streaming `offer` at `fps`. `EBUSY` when another program holds the device.
    fn start(&mut self, offer: &FormatOffer, fps: Option<f64>) -> std::io::Result<()>;
    /// Waits for the next buffer. `ENODEV` (or any error) mid-stream means it is gone.
    fn capture(&mut self) -> std::io::Result<Captured>;
}

/// Opens a device, again after it went away.
pub trait DeviceOpener: Send {
    /// What is opened, for messages.
    fn name(&self) -> String;
    /// Opens it. `ENOENT`/`ENODEV`/`ENXIO` when it is not there.
    fn open(&mut self) -> std::io::Result<Box<dyn CaptureDevice>>;
    /// The devices that exist, for the error when this one does not.
    fn available(&self) -> Vec<String> {
        Vec::new()
    }
}

/// What the caller wants from a camera.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CameraRequest {
    /// Exact size, px; the largest offered when `None`.
    pub size: Option<(u32, u32)>,
    /// Frame rate, frames/s; the device's default when `None`.
    pub fps: Option<f64>,
    /// Only this fourcc (MJPG or YUYV); MJPEG is preferred at equal size when `None`.
    pub fourcc: Option<[u8; 4]>,
}

impl CameraRequest {
    fn describe(&self) -> String {
        let mut s = match self.fourcc {
            Some(f) => String::from_utf8_lossy(&f).into_owned(),
            None => "MJPG or YUYV".into(),
        };
        if let Some((w, h)) = self.size {
            s += &format!(" {w}x{h}");
        }
        if let Some(f) = self.fps {
            s += &format!(" at {f} fps");
        }
        s
    }
}

/// Picks the offer to use, or `None`.
pub fn negotiate(offers: &[FormatOffer], req: &CameraRequest) -> Option<FormatOffer> {
    offers
        .iter()
        .filter(|o| o.fourcc == MJPG || o.fourcc == YUYV)
        .filter(|o| req.fourcc.is_none_or(|f| f == o.fourcc))
        .filter(|o| req.size.is_none_or(|s| s == (o.width, o.height)))
        .filter(|o| {
            req.fps
                .is_none_or(|f| o.fps.is_empty() || o.fps.iter().any(|r| (r - f).abs() < 0.01 * f))
        })
        .max_by_key(|o| (u64::from(o.width) * u64::from(o.height), o.fourcc == MJPG))
        .cloned()
}

fn offers_text(offers: &[FormatOffer]) -> String {
    if offers.is_empty() {
        "no formats".into()
    } else {
        offers
            .iter()
            .map(|o| o.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn is_absent(e: &std::io::Error) -> bool {
    e.kind() == std::io::ErrorKind::NotFound
        || matches!(e.raw_os_error(), Some(2) | Some(6) | Some(19))
}

const EBUSY: i32 = 16;

/// First wait before trying to reopen an unplugged camera; it doubles up to the maximum.
const RECONNECT_FIRST: Duration = Duration::from_millis(100);
/// Longest wait between reopening tries: a replugged UVC camera enumerates within ~1-2 s.
const RECONNECT_MAX: Duration = Duration::from_secs(2);

/// A camera as a raw source: negotiates on open, reconnects with backoff when it goes away.
pub struct Camera {
    opener: Box<dyn DeviceOpener>,
    request: CameraRequest,
    device: Option<Box<dyn CaptureDevice>>,
    format: FormatOffer,
    sequence: u64,
    /// Give up when the camera has been away this long.
    pub reconnect_timeout: Duration,
    lost: Option<(Instant, f64, String)>,
}

impl Camera {
    /// Opens and starts the device; a missing or busy device, or one without a usable format,
    /// is an error naming what it offers.
    pub fn open(mut opener: Box<dyn DeviceOpener>, request: CameraRequest) -> Result<Self> {
        let (device, format) = start(opener.as_mut(), &request)?;
        Ok(Self {
            opener,
            request,
            device: Some(device),
            format,
            sequence: 0,
            reconnect_timeout: Duration::from_secs(30),
            lost: None,
        })
    }

    /// The negotiated format.
    pub fn format(&self) -> &FormatOffer {
        &self.format
    }
}

fn start(
    opener: &mut dyn DeviceOpener,
    request: &CameraRequest,
) -> Result<(Box<dyn CaptureDevice>, FormatOffer)> {
    let name = opener.name();
    let mut dev = opener.open().map_err(|e| {
        if is_absent(&e) {
            let avail = opener.available();
            IoError::DeviceMissing {
                device: name.clone(),
                hint: if avail.is_empty() {
                    "; no V4L2 capture device is present".into()
                } else {
                    format!("; present: {}", avail.join(", "))
                },
            }
        } else if e.raw_os_error() == Some(EBUSY) {
            IoError::DeviceBusy {
                device: name.clone(),
                offers: "(cannot list: the device cannot be opened)".into(),
            }
        } else {
            IoError::Device {
                device: name.clone(),
                source: e,
            }
        }
    })?;
    let offers = dev.offers().map_err(|e| IoError::Device {
        device: name.clone(),
        source: e,
    })?;
    let Some(format) = negotiate(&offers, request) else {
        return Err(IoError::NoUsableFormat {
            device: name,
            wanted: request.describe(),
            offers: offers_text(&offers),
        });
    };
    dev.start(&format, request.fps).map_err(|e| {
        if e.raw_os_error() == Some(EBUSY) {
            IoError::DeviceBusy {
                device: name.clone(),
                offers: offers_text(&offers),
            }
        } else {
            IoError::Device {
                device: name.clone(),
                source: e,
            }
        }
    })?;
    Ok((dev, format))
}

impl RawSource for Camera {
    fn next_raw(&mut self) -> Option<Result<RawItem>> {
        loop {
            if let Some((since, since_s, why)) = &self.lost {
                let mut wait = RECONNECT_FIRST;
                loop {
                    if since.elapsed() > self.reconnect_timeout {
                        return Some(Err(IoError::Device {
                            device: self.opener.name(),
                            source: std::io::Error::other(format!(
                                "{why}; not back after {:.0} s",
                                self.reconnect_timeout.as_secs_f64()
                            )),
                        }));
                    }
                    std::thread::sleep(wait);
                    wait = (wait * 2).min(RECONNECT_MAX);
                    if let Ok((dev, fmt)) = start(self.opener.as_mut(), &self.request) {
                        if fmt.width == self.format.width && fmt.height == self.format.height {
                            self.device = Some(dev);
                            break;
                        }
                    }
                }
                let gap_s = monotonic_s() - since_s;
                let reason = format!("{why}; reconnected after {gap_s:.2} s");
                // Frames the camera would have delivered meanwhile count as dropped.
                let rate = self
                    .request
                    .fps
                    .or_else(|| self.format.fps.first().copied());
                if let Some(r) = rate {
                    self.sequence += (gap_s * r).round().max(0.0) as u64;
                }
                self.lost = None;
                return Some(Ok(RawItem::Gap { gap_s, reason }));
            }
            let dev = self.device.as_mut()?;
            match dev.capture() {
                Ok(c) => {
                    let timestamp_s = c.driver_timestamp_s.unwrap_or_else(monotonic_s);
                    let sequence = self.sequence;
                    self.sequence += 1;
                    if c.error_flag {
                        return Some(Ok(RawItem::Skipped {
                            sequence,
                            reason: "the driver flagged the buffer as corrupt".into(),
                        }));
                    }
                    let payload = if self.format.fourcc == MJPG {
                        Payload::Jpeg(c.data)
                    } else {
                        Payload::Yuyv {
                            width: self.format.width,
                            height: self.format.height,
                            data: c.data,
                        }
                    };
                    return Some(Ok(RawItem::Frame(RawFrame {
                        sequence,
                        timestamp_s,
                        name: format!("{}#{sequence}", self.opener.name()),
                        payload,
                    })));
                }
                Err(e) => {
                    self.device = None;
                    self.lost = Some((
                        Instant::now(),
                        monotonic_s(),
                        format!("camera {} went away ({e})", self.opener.name()),
                    ));
                }
            }
        }
    }

    fn is_live(&self) -> bool {
        true
    }

    fn fps(&self) -> Option<f64> {
        self.request
            .fps
            .or_else(|| self.format.fps.first().copied())
    }
}

/// Resolves a camera argument: a path (`/dev/video0`), a bare `video0`, or a
/// `/dev/v4l/by-id` name (or a unique part of one, e.g. `GelSight`).
pub fn resolve_device(arg: &str) -> Result<PathBuf> {
    let p = Path::new(arg);
    if arg.starts_with('/') || arg.starts_with('.') {
        return Ok(p.to_path_buf());
    }
    if arg.starts_with("video") && arg[5..].chars().all(|c| c.is_ascii_digit()) {
        return Ok(Path::new("/dev").join(arg));
    }
    let by_id = Path::new(BY_ID);
    if by_id.join(arg).exists() {
        return Ok(by_id.join(arg));
    }
    let hits: Vec<String> = list_by_id()
        .into_iter()
        .filter(|n| n.to_lowercase().contains(&arg.to_lowercase()) && n.ends_with("index0"))
        .collect();
    match hits.as_slice() {
        [one] => Ok(by_id.join(one)),
        [] => Err(IoError::DeviceMissing {
            device: arg.into(),
            hint: present_hint(),
        }),
        many => Err(IoError::Spec(format!(
            "camera {arg:?} matches several devices: {}",
            many.join(", ")
        ))),
    }
}

const BY_ID: &str = "/dev/v4l/by-id";

fn list_by_id() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(BY_ID)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn list_video_nodes() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir("/dev")
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("video"))
                .map(|n| format!("/dev/{n}"))
                .collect()
        })
        .unwrap_or_default();
    v.sort_by(|a, b| crate::files::natural_cmp(a, b));
    v
}

fn present_hint() -> String {
    let mut all = list_video_nodes();
    all.extend(list_by_id().into_iter().map(|n| format!("{BY_ID}/{n}")));
    if all.is_empty() {
        "; no V4L2 capture device is present".into()
    } else {
        format!("; present: {}", all.join(", "))
    }
}

/// Opens a V4L2 device node.
pub struct V4l2Opener {
    path: PathBuf,
}

impl V4l2Opener {
    /// The device at `path`.
    pub fn new(path: PathBuf) -> Self {
        Self { path }
    }
}

impl DeviceOpener for V4l2Opener {
    fn name(&self) -> String {
        self.path.display().to_string()
    }

    fn available(&self) -> Vec<String> {
        let mut all = list_video_nodes();
        all.extend(list_by_id().into_iter().map(|n| format!("{BY_ID}/{n}")));
        all
    }

    #[cfg(target_os = "linux")]
    fn open(&mut self) -> std::io::Result<Box<dyn CaptureDevice>> {
        Ok(Box::new(v4l2::LinuxDevice::open(&self.path)?))
    }

    #[cfg(not(target_os = "linux"))]
    fn open(&mut self) -> std::io::Result<Box<dyn CaptureDevice>> {
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "V4L2 cameras are read on Linux only",
        ))
    }
}

#[cfg(target_os = "linux")]
mod v4l2 {
    use super::*;
    use linuxvideo::format::{FrameIntervals, FrameSizes, PixFormat, PixelFormat};
    use linuxvideo::stream::ReadStream;
    use linuxvideo::{BufType, Device, Fract};

    pub struct LinuxDevice {
        path: PathBuf,
        device: Option<Device>,
        stream: Option<ReadStream>,
    }

    impl LinuxDevice {
        pub fn open(path: &Path) -> std::io::Result<Self> {
            Ok(Self {
                path: path.to_path_buf(),
                device: Some(Device::open(path)?),
                stream: None,
            })
        }
    }

    fn rates(dev: &Device, pf: PixelFormat, w: u32, h: u32) -> Vec<f64> {
        match dev.frame_intervals(pf, w, h) {
            Ok(FrameIntervals::Discrete(v)) => v
                .iter()
                .map(|i| i.fract())
                .filter(|f| f.numerator() > 0)
                .map(|f| f64::from(f.denominator()) / f64::from(f.numerator()))
                .collect(),
            _ => Vec::new(),
        }
    }

    impl CaptureDevice for LinuxDevice {
        fn offers(&mut self) -> std::io::Result<Vec<FormatOffer>> {
            let dev = self
                .device
                .as_ref()
                .ok_or_else(|| std::io::Error::other("already streaming"))?;
            let mut out = Vec::new();
            for desc in dev.formats(BufType::VIDEO_CAPTURE) {
                let pf = desc?.pixel_format();
                let fourcc = pf.as_fourcc();
                match dev.frame_sizes(pf) {
                    Ok(FrameSizes::Discrete(sizes)) => {
                        for s in sizes {
                            out.push(FormatOffer {
                                fourcc,
                                width: s.width(),
                                height: s.height(),
                                fps: rates(dev, pf, s.width(), s.height()),
                            });
                        }
                    }
                    Ok(other) => out.push(FormatOffer {
                        fourcc,
                        width: other.max_width(),
                        height: other.max_height(),
                        fps: Vec::new(),
                    }),
                    Err(_) => {}
                }
            }
            Ok(out)
        }

        fn start(&mut self, offer: &FormatOffer, fps: Option<f64>) -> std::io::Result<()> {
            let dev = match self.device.take() {
                Some(d) => d,
                None => Device::open(&self.path)?,
            };
            let pf = PixelFormat::from_fourcc(offer.fourcc);
            let cap = dev.video_capture(PixFormat::new(offer.width, offer.height, pf))?;
            let got = cap.format();
            if got.width() != offer.width || got.height() != offer.height {
                return Err(std::io::Error::other(format!(
                    "the driver gave {}x{} instead of {}x{}",
                    got.width(),
                    got.height(),
                    offer.width,
                    offer.height
                )));
            }
            if let Some(f) = fps {
                // Frame interval 1000 / (1000 fps) s: keeps rates like 29.97 representable.
                let _ = cap.set_frame_interval(Fract::new(1000, (f * 1000.0).round() as u32));
            }
            self.stream = Some(cap.into_stream()?);
            Ok(())
        }

        fn capture(&mut self) -> std::io::Result<Captured> {
            let stream = self
                .stream
                .as_mut()
                .ok_or_else(|| std::io::Error::other("not streaming"))?;
            // linuxvideo 0.3 does not expose the buffer's driver timestamp: the dequeue time
            // on the monotonic clock stands in for it.
            stream.dequeue(|buf| {
                Ok(Captured {
                    data: buf.to_vec(),
                    driver_timestamp_s: None,
                    error_flag: buf.is_error(),
                })
            })
        }
    }
}
