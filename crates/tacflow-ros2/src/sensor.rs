//! `tacflow-ros2 sensor`: one tactile sensor as a ROS 2 node. Frames come from any tacflow
//! source (a camera, the `gelsight-mini` preset, a video, a recording, an MCAP file) or from a
//! subscribed `sensor_msgs/msg/CompressedImage` (JPEG, PNG) or `Image` (rgb8, bgr8) topic; the
//! first frame, or `--reference FILE`, is the reference. Each frame's features go out as a
//! `tacflow_msgs/msg/TactileFeatures` on `NS/features` (reliable), with the numbers of
//! `tacflow features` on the same frames.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use image::RgbImage;
use ros2_client::Publisher;
use tacflow::{FrameInfo, MarkerTracker, SensorScale};
use tacflow_io::source::{DecodeStage, RawFrame};
use tacflow_io::{DctScale, Item, Preset};
use tacflow_msgs::sensor_msgs::{CompressedImage, Image};
use tacflow_msgs::tactile::{MarkerField, NodeState, TactileFeatures};
use tacflow_run::{FrameStream, SourceSpec};

use crate::node::{
    header, reliable_qos, sensor_data_qos, stop_flag, stopped, topic_name, Checked, CheckedSeed,
    Latencies, Problems, RosNode, StampClock, Stamps,
};

/// Seconds between two state messages.
const STATE_PERIOD: Duration = Duration::from_secs(1);
/// How long a subscription loop sleeps when no message is waiting: short against a frame
/// period (40 ms at 25 frames/s), long enough not to spin a core.
const IDLE_WAIT: Duration = Duration::from_millis(1);
/// JPEG quality of the annotated frames.
const ANNOTATED_QUALITY: u8 = 85;

/// The message type of `--subscribe`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum ImageType {
    /// `sensor_msgs/msg/CompressedImage` (JPEG or PNG).
    #[default]
    Compressed,
    /// `sensor_msgs/msg/Image` (rgb8 or bgr8).
    Raw,
}

#[derive(Debug, Args)]
pub struct SensorArgs {
    /// Frames: a video, recording (AVI or MCAP), raw MJPEG stream, images, or a camera
    /// (`/dev/videoN`, `videoN`, `gelsight-mini[=DEVICE]`), as `tacflow features` takes them.
    #[arg(conflicts_with = "subscribe")]
    sources: Vec<PathBuf>,
    /// A camera (as `tacflow features --camera`).
    #[arg(long, conflicts_with_all = ["sources", "subscribe"])]
    camera: Option<String>,
    /// Take frames from this ROS 2 topic instead (e.g. `/camera/image/compressed`).
    #[arg(long)]
    subscribe: Option<String>,
    /// The message type of the --subscribe topic.
    #[arg(long, value_enum, default_value_t)]
    image_type: ImageType,
    /// The node's namespace: it publishes on NS/features (and NS/markers,
    /// NS/annotated/compressed, NS/state).
    #[arg(long, default_value = "/tacflow")]
    namespace: String,
    /// The header frame_id of the messages (default: the namespace's last name).
    #[arg(long)]
    frame_id: Option<String>,
    /// Reference (no-contact) frame, decoded as the frames are; default the first frame.
    #[arg(long, short)]
    reference: Option<PathBuf>,
    /// Also publish every marker (tacflow_msgs/msg/MarkerField) on NS/markers.
    #[arg(long)]
    markers: bool,
    /// Publish the annotate drawing as JPEG on NS/annotated/compressed at most this often,
    /// frames/s.
    #[arg(long, value_parser = positive)]
    annotated_hz: Option<f64>,
    /// Decode as this camera preset does (`gelsight-mini`: 1/8 DCT scale, border cropped).
    #[arg(long, value_parser = crate_preset)]
    preset: Option<Preset>,
    /// JPEG DCT scale (1, 1/2, 1/4, 1/8).
    #[arg(long, default_value = "1", value_parser = scale, conflicts_with = "preset")]
    dct_scale: DctScale,
    /// Replay recordings and videos at their recorded rate.
    #[arg(long)]
    realtime: bool,
    /// The image topic of an MCAP source.
    #[arg(long)]
    topic: Option<String>,
    /// mm of gel per frame px, for the mm fields (NaN without).
    #[arg(long, value_parser = positive)]
    mm_per_px: Option<f64>,
    /// Match every frame against the reference alone instead of tracking the sequence.
    #[arg(long)]
    no_tracking: bool,
    /// The clock of the messages' stamps (a subscribed frame keeps its publisher's stamp).
    #[arg(long, value_enum, default_value_t, conflicts_with = "subscribe")]
    stamps: StampClock,
    /// Before the first frame, wait until NS/features has this many subscribers (at most
    /// [`WAIT_SUBSCRIBERS_MAX`]), then [`DISCOVERY_SETTLE`] for them to match this node: a
    /// replay into a graph whose consumers are still starting.
    #[arg(long, default_value_t = 0)]
    wait_subscribers: usize,
}

/// After `--wait-subscribers` is met, how long the subscribers get to discover this node's
/// writers before the first frame: a few discovery round trips on a loaded host.
const DISCOVERY_SETTLE: Duration = Duration::from_millis(300);

/// The longest wait for `--wait-subscribers`.
const WAIT_SUBSCRIBERS_MAX: Duration = Duration::from_secs(30);

fn positive(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("a positive number, not {s:?}")),
    }
}

fn crate_preset(s: &str) -> std::result::Result<Preset, String> {
    tacflow_io::preset(s).map_err(|e| e.to_string())
}

fn scale(s: &str) -> std::result::Result<DctScale, String> {
    DctScale::parse(s).ok_or_else(|| format!("{s:?}: expected 1, 1/2, 1/4 or 1/8"))
}

/// The sensor node's publishers and tracker.
struct Sensor {
    features: Publisher<TactileFeatures>,
    markers: Option<Publisher<MarkerField>>,
    annotated: Option<(Publisher<CompressedImage>, Duration, Option<Instant>)>,
    state: Publisher<NodeState>,
    annotator: tacflow_annotate::Annotator,
    tracker: Option<MarkerTracker>,
    reference: Option<(RgbImage, String)>,
    config: tacflow::TrackerConfig,
    scale: Option<SensorScale>,
    frame_id: String,
    stamps: Stamps,
    problems: Problems,
    latencies: Latencies,
    taken: u64,
    published: u64,
    last_state: Instant,
}

impl Sensor {
    /// Tracks one frame and publishes its messages.
    fn frame(&mut self, info: FrameInfo, image: &RgbImage) -> Result<()> {
        self.taken += 1;
        if self.tracker.is_none() {
            let (reference, name) = match self.reference.take() {
                Some(r) => r,
                None => (image.clone(), info.name.clone()),
            };
            self.tracker = Some(tacflow_run::open_tracker(&reference, &name, &self.config)?);
        }
        let tracker = self.tracker.as_mut().expect("made above");
        let frame = match tracker.process(image) {
            Ok(f) => f,
            Err(e) => {
                // A frame of another size than the reference, or one the tracker refuses:
                // counted, not the end of the node.
                self.problems.note("size", format!("{}: {e}", info.name));
                return Ok(());
            }
        };
        let record = tacflow_run::row::record(&info, &frame, false, self.scale.as_ref());
        let mut message = tacflow_msgs::features_of_record(&record, &self.frame_id);
        message.header = header(self.stamps.stamp_of(info.timestamp_s), &self.frame_id);
        self.features
            .publish(message)
            .map_err(|e| anyhow::anyhow!("publishing features: {e:?}"))?;
        self.published += 1;
        self.latencies
            .push((tacflow_io::monotonic_s() - info.received_s) * 1e3);
        if let Some(p) = &self.markers {
            let mut field = tacflow_msgs::marker_field_of_frame(&info, &frame, &self.frame_id);
            field.header = header(self.stamps.stamp_of(info.timestamp_s), &self.frame_id);
            p.publish(field)
                .map_err(|e| anyhow::anyhow!("publishing markers: {e:?}"))?;
        }
        if let Some((p, period, last)) = &mut self.annotated {
            if last.is_none_or(|l| l.elapsed() >= *period) {
                *last = Some(Instant::now());
                let mut drawn = image.clone();
                self.annotator.draw_markers(&mut drawn, &frame);
                let mut jpeg = Vec::new();
                image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, ANNOTATED_QUALITY)
                    .encode_image(&drawn)
                    .context("encoding the annotated frame")?;
                let m = CompressedImage {
                    header: header(self.stamps.stamp_of(info.timestamp_s), &self.frame_id),
                    format: "jpeg".into(),
                    data: jpeg,
                };
                // Best effort: a full queue is not a reason to stop.
                let _ = p.publish(m);
            }
        }
        self.state_now(false)
    }

    /// Publishes the state once a [`STATE_PERIOD`] (or now, when `force`).
    fn state_now(&mut self, force: bool) -> Result<()> {
        if !force && self.last_state.elapsed() < STATE_PERIOD {
            return Ok(());
        }
        self.last_state = Instant::now();
        let s = self.problems.state(
            "sensor",
            self.stamps.stamp_of(tacflow_io::monotonic_s()),
            self.taken,
            self.published,
        );
        self.state
            .publish(s)
            .map_err(|e| anyhow::anyhow!("publishing the state: {e:?}"))
    }
}

pub fn run(a: SensorArgs) -> Result<()> {
    let stop = stop_flag()?;
    let frame_id = a.frame_id.clone().unwrap_or_else(|| {
        a.namespace
            .trim_end_matches('/')
            .rsplit('/')
            .next()
            .filter(|s| !s.is_empty())
            .unwrap_or("tacflow")
            .to_string()
    });
    let decode = tacflow_io::DecodeOptions {
        scale: a.dct_scale,
        ..tacflow_io::DecodeOptions::default()
    };
    let decode = a.preset.as_ref().map_or(decode, |p| p.decode);
    let reference = match &a.reference {
        Some(p) => Some((
            tacflow_run::reference::load_reference_file(p, decode)?,
            p.display().to_string(),
        )),
        None => None,
    };
    // The source is opened (and checked) before the node appears on the network.
    let stream = match &a.subscribe {
        Some(_) => None,
        None => {
            let mut spec = SourceSpec::paths_or_camera(a.sources.clone(), a.camera.clone())?;
            spec.preset = a.preset.clone();
            spec.dct_scale = a.dct_scale;
            spec.realtime = a.realtime;
            spec.topic = a.topic.clone();
            Some(FrameStream::open(spec)?)
        }
    };
    let mut ros = RosNode::new(&a.namespace, "tacflow_sensor")?;
    let features = ros.publisher(&topic_name(&a.namespace, "features")?, &reliable_qos())?;
    let markers = match a.markers {
        true => Some(ros.publisher(&topic_name(&a.namespace, "markers")?, &reliable_qos())?),
        false => None,
    };
    let annotated = match a.annotated_hz {
        Some(hz) => Some((
            ros.publisher(
                &topic_name(&a.namespace, "annotated/compressed")?,
                &sensor_data_qos(),
            )?,
            Duration::from_secs_f64(1.0 / hz),
            None,
        )),
        None => None,
    };
    let state = ros.publisher(&topic_name(&a.namespace, "state")?, &reliable_qos())?;
    let waited = Instant::now();
    while features.get_subscription_count(&ros.node) < a.wait_subscribers && !stopped(&stop) {
        anyhow::ensure!(
            waited.elapsed() < WAIT_SUBSCRIBERS_MAX,
            "{}/features has {} of the {} subscribers waited for after {} s",
            a.namespace,
            features.get_subscription_count(&ros.node),
            a.wait_subscribers,
            WAIT_SUBSCRIBERS_MAX.as_secs()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    if a.wait_subscribers > 0 {
        // Discovery runs both ways: this writer has matched its subscribers, but a volatile
        // reader that learns of the writer only after the first frame was sent starts after
        // it (seen with cyclonedds under load: frame 0 lost). Give its side time to match.
        std::thread::sleep(DISCOVERY_SETTLE);
    }
    let mut sensor = Sensor {
        features,
        markers,
        annotated,
        state,
        annotator: tacflow_annotate::Annotator::new(Default::default())?,
        tracker: None,
        reference,
        config: tacflow::TrackerConfig {
            track_sequence: !a.no_tracking,
            ..tacflow::TrackerConfig::default()
        },
        scale: a.mm_per_px.map(SensorScale::new).transpose()?,
        frame_id,
        stamps: Stamps::new(a.stamps),
        problems: Problems::default(),
        latencies: Latencies::default(),
        taken: 0,
        published: 0,
        last_state: Instant::now(),
    };
    match (stream, &a.subscribe) {
        (Some(mut stream), _) => {
            eprintln!(
                "tacflow-ros2 sensor: {} -> {}/features",
                stream.description(),
                a.namespace
            );
            for note in stream.notes() {
                eprintln!("tacflow-ros2 sensor: {}: {note}", stream.description());
            }
            while !stopped(&stop) {
                let Some(next) = stream.next_frame() else {
                    break;
                };
                let sf = next?;
                for (sequence, reason) in &sf.skipped_before {
                    sensor
                        .problems
                        .note("skipped", format!("frame {sequence}: {reason}"));
                }
                sensor.frame(sf.frame.info, &sf.frame.image)?;
            }
        }
        (None, Some(topic)) => {
            subscribe(&mut ros, &mut sensor, topic, a.image_type, decode, &stop)?;
        }
        (None, None) => unreachable!("a stream is opened without --subscribe"),
    }
    sensor.state_now(true)?;
    crate::node::linger();
    eprintln!(
        "tacflow-ros2 sensor: {} frames taken, {} published; receipt to published: {}",
        sensor.taken,
        sensor.published,
        sensor.latencies.summary()
    );
    Ok(())
}

/// Frames from a ROS 2 image topic until stopped. A malformed payload, a wrong encoding or a
/// frame of another size is counted (logged once per kind), never the end of the node.
fn subscribe(
    ros: &mut RosNode,
    sensor: &mut Sensor,
    topic: &str,
    kind: ImageType,
    decode: tacflow_io::DecodeOptions,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    eprintln!("tacflow-ros2 sensor: {topic} -> features");
    // A subscribed frame's stamp is on its publisher's clock already: passed on as it is.
    sensor.stamps = Stamps::new(StampClock::Source);
    let mut frames = Frames {
        topic,
        stage: DecodeStage::new(decode),
        sequence: 0,
    };
    match kind {
        ImageType::Compressed => {
            take_frames::<CompressedImage>(ros, sensor, &mut frames, stop, |m| {
                (
                    m.header.stamp.seconds(),
                    tacflow_io::mcap::payload_of_compressed(m),
                )
            })
        }
        ImageType::Raw => take_frames::<Image>(ros, sensor, &mut frames, stop, |m| {
            (
                m.header.stamp.seconds(),
                tacflow_io::mcap::payload_of_image(&m),
            )
        }),
    }
}

/// A subscribed topic's frames: its decode stage and the next frame's sequence number.
struct Frames<'a> {
    topic: &'a str,
    stage: DecodeStage,
    sequence: u64,
}

/// Takes `M` messages from `frames.topic` until stopped; `payload_of` gives each one's stamp
/// (s) and frame.
fn take_frames<M: tacflow_msgs::Message + serde::de::DeserializeOwned + 'static>(
    ros: &mut RosNode,
    sensor: &mut Sensor,
    frames: &mut Frames<'_>,
    stop: &std::sync::atomic::AtomicBool,
    payload_of: impl Fn(
        M,
    ) -> (
        f64,
        std::result::Result<tacflow_io::source::Payload, String>,
    ),
) -> Result<()> {
    let topic = frames.topic;
    let name = topic_name("", topic.trim_start_matches('/'))?;
    let sub = ros.checked_subscription::<M>(&name, &sensor_data_qos())?;
    while !stopped(stop) {
        match sub.take_seed(CheckedSeed::default()) {
            Ok(Some((Checked(Ok(m)), _))) => {
                let (t, payload) = payload_of(m);
                deliver(sensor, frames, t, payload)?;
            }
            Ok(Some((Checked(Err(e)), _))) => {
                sensor.problems.note("malformed", format!("{topic}: {e}"))
            }
            Ok(None) => {
                sensor.state_now(false)?;
                std::thread::sleep(IDLE_WAIT);
            }
            Err(e) => sensor.problems.note("malformed", format!("{topic}: {e:?}")),
        }
    }
    Ok(())
}

/// Decodes one subscribed frame (the sources' own decoder and size check) and tracks it.
fn deliver(
    sensor: &mut Sensor,
    frames: &mut Frames<'_>,
    stamp_s: f64,
    payload: std::result::Result<tacflow_io::source::Payload, String>,
) -> Result<()> {
    let received = tacflow_io::monotonic_s();
    let topic = frames.topic;
    let s = frames.sequence;
    frames.sequence += 1;
    let payload = match payload {
        Ok(p) => p,
        Err(reason) => {
            sensor
                .problems
                .note("encoding", format!("{topic}#{s}: {reason}"));
            return Ok(());
        }
    };
    let raw = RawFrame {
        sequence: s,
        timestamp_s: stamp_s,
        name: format!("{topic}#{s}"),
        payload,
    };
    match frames.stage.decode(Item::Frame(raw)) {
        Item::Frame(mut f) => {
            f.info.received_s = received;
            sensor.frame(f.info, &f.image)
        }
        Item::Skipped { reason, .. } => {
            let kind = if reason.contains(" px, the stream is ") {
                "size"
            } else {
                "decode"
            };
            sensor.problems.note(kind, reason);
            Ok(())
        }
        Item::Gap { .. } => Ok(()),
    }
}
