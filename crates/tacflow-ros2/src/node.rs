//! What every node shares: the ROS 2 context and node, the QoS profiles, topic names, the
//! clocks of stamps, the stop flag (SIGINT, SIGTERM), and the counters of inputs a node could
//! not use (each kind logged once, all counted in its state topic).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{Context as _, Result};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde::{de::DeserializeOwned, Serialize};
use tacflow_msgs::std_msgs::Header;
use tacflow_msgs::tactile::NodeState;
use tacflow_msgs::{Message, Time};

/// Messages a reliable topic keeps for a late or slow reader: 4 s of features at 25 frames/s.
const RELIABLE_DEPTH: usize = 100;
/// Messages an image topic keeps (the sensor-data profile keeps few: the newest frame wins).
const SENSOR_DATA_DEPTH: usize = 5;
/// How long a reliable publisher may block when a reader's queue is full.
const RELIABLE_MAX_BLOCK: Duration = Duration::from_millis(100);

/// The sensor-data profile of ROS 2 (rmw_qos_profile_sensor_data): best effort, keep last,
/// volatile. For images.
pub fn sensor_data_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: SENSOR_DATA_DEPTH,
        })
}

/// Reliable, keep last [`RELIABLE_DEPTH`], volatile: features, pairs and commands.
pub fn reliable_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(RELIABLE_MAX_BLOCK),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: RELIABLE_DEPTH,
        })
}

/// A ROS 2 node with its DDS participant, its discovery spinner on a thread of its own.
pub struct RosNode {
    /// The node.
    pub node: Node,
    _context: Context,
}

/// `NS` + `/` + `name`: an absolute topic name (`/tacflow/left` and `features` give
/// `/tacflow/left/features`, `rt/tacflow/left/features` on DDS).
pub fn topic_name(namespace: &str, name: &str) -> Result<Name> {
    let ns = namespace.trim_end_matches('/');
    let full = format!("{ns}/{name}");
    let full = if full.starts_with('/') {
        full
    } else {
        format!("/{full}")
    };
    Name::parse(&full).map_err(|e| anyhow::anyhow!("{full:?} is not a ROS 2 topic name: {e:?}"))
}

/// The `package/msg/Name` of `M` as ros2-client's type name.
fn type_name<M: Message>() -> MessageTypeName {
    let mut parts = M::NAME.split('/');
    let pkg = parts.next().unwrap_or_default();
    let name = parts.next_back().unwrap_or_default();
    MessageTypeName::new(pkg, name)
}

impl RosNode {
    /// A node named `name` in `namespace` (the DDS domain from `ROS_DOMAIN_ID`, default 0).
    pub fn new(namespace: &str, name: &str) -> Result<Self> {
        let context = Context::new().context("starting DDS (the ROS 2 context)")?;
        let ns = namespace.trim_end_matches('/');
        let ns = if ns.is_empty() { "/" } else { ns };
        let node_name = NodeName::new(ns, name)
            .map_err(|e| anyhow::anyhow!("{ns:?}/{name:?} is not a ROS 2 node name: {e:?}"))?;
        let mut node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false))
            .context("creating the ROS 2 node")?;
        let spinner = node.spinner().context("starting the node's spinner")?;
        std::thread::Builder::new()
            .name("ros2-spinner".into())
            .spawn(move || {
                // Runs until the node is dropped.
                let _ = futures::executor::block_on(spinner.spin());
            })
            .context("starting the spinner thread")?;
        Ok(Self {
            node,
            _context: context,
        })
    }

    /// A publisher of `M` on `topic` with `qos`.
    pub fn publisher<M: Message + Serialize>(
        &mut self,
        topic: &Name,
        qos: &QosProfile,
    ) -> Result<Publisher<M>> {
        let t = self
            .node
            .create_topic(topic, type_name::<M>(), qos)
            .with_context(|| format!("creating topic {topic}"))?;
        self.node
            .create_publisher::<M>(&t, Some(qos.clone()))
            .with_context(|| format!("publishing on {topic}"))
    }

    /// A subscription to `M` on `topic` whose every sample is taken: one that does not decode
    /// as an `M` comes as [`Checked`]'s error instead of vanishing in the DDS layer. Take with
    /// `take_seed(CheckedSeed::default())`.
    pub fn checked_subscription<M: Message + DeserializeOwned + 'static>(
        &mut self,
        topic: &Name,
        qos: &QosProfile,
    ) -> Result<Subscription<Checked<M>>> {
        let t = self
            .node
            .create_topic(topic, type_name::<M>(), qos)
            .with_context(|| format!("creating topic {topic}"))?;
        self.node
            .create_subscription::<Checked<M>>(&t, Some(qos.clone()))
            .with_context(|| format!("subscribing to {topic}"))
    }

    /// A subscription to `M` on `topic` with `qos`.
    pub fn subscription<M: Message + DeserializeOwned + 'static>(
        &mut self,
        topic: &Name,
        qos: &QosProfile,
    ) -> Result<Subscription<M>> {
        let t = self
            .node
            .create_topic(topic, type_name::<M>(), qos)
            .with_context(|| format!("creating topic {topic}"))?;
        self.node
            .create_subscription::<M>(&t, Some(qos.clone()))
            .with_context(|| format!("subscribing to {topic}"))
    }
}

/// A sample: the message, or why its payload does not decode as one (a malformed payload).
pub struct Checked<M>(pub std::result::Result<M, String>);

/// Decodes a sample as [`Checked`]: the message's own decoding, its error kept as a value.
pub struct CheckedSeed<M>(std::marker::PhantomData<fn() -> M>);

impl<M> Default for CheckedSeed<M> {
    fn default() -> Self {
        Self(std::marker::PhantomData)
    }
}

impl<M> Clone for CheckedSeed<M> {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl<'de, M: serde::Deserialize<'de>> serde::de::DeserializeSeed<'de> for CheckedSeed<M> {
    type Value = Checked<M>;

    fn deserialize<D: serde::Deserializer<'de>>(
        self,
        d: D,
    ) -> std::result::Result<Checked<M>, D::Error> {
        Ok(Checked(M::deserialize(d).map_err(|e| e.to_string())))
    }
}

/// How long a node stays after its last message: DDS sends and repeats reliable samples from
/// its own thread until the readers acknowledge them, and ros2-client does not expose that
/// wait (rustdds' `wait_for_acknowledgments`), so a node that exited at once could take its
/// last messages with it. A few heartbeat periods on loopback or a LAN.
pub const LINGER: Duration = Duration::from_millis(500);

/// Waits [`LINGER`] before a node exits.
pub fn linger() {
    std::thread::sleep(LINGER);
}

/// Set by SIGINT or SIGTERM: every node's loop ends, publishes its last state and exits 0.
pub fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::SeqCst))
        .context("installing the SIGINT/SIGTERM handler")?;
    Ok(stop)
}

/// Whether a node was asked to stop.
pub fn stopped(flag: &AtomicBool) -> bool {
    flag.load(Ordering::SeqCst)
}

/// How message stamps relate to tacflow's monotonic clock (`tacflow_io::monotonic_s`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum StampClock {
    /// The system clock (seconds since 1970), as ROS 2 stamps are: the monotonic capture time
    /// plus the system clock's offset, measured once when the node starts. Stamps of nodes in
    /// different processes (or machines with synchronised clocks) compare.
    #[default]
    System,
    /// The source's own times as they are (a recording's recorded times): two recordings made
    /// by one `tacflow record` pair by them.
    Source,
}

/// Seconds on the system clock (since 1970).
pub fn system_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Converts between tacflow's monotonic clock and message stamps.
#[derive(Clone, Copy, Debug)]
pub struct Stamps {
    clock: StampClock,
    /// System time minus monotonic time, s, at the node's start.
    offset_s: f64,
}

impl Stamps {
    /// Stamps on `clock`, its offset measured now.
    pub fn new(clock: StampClock) -> Self {
        let mono = tacflow_io::monotonic_s();
        Self {
            clock,
            offset_s: system_s() - mono,
        }
    }

    /// The stamp (s) of a frame captured at `t_s` (s on the monotonic clock, or the source's).
    pub fn stamp_of(&self, t_s: f64) -> f64 {
        match self.clock {
            StampClock::System => t_s + self.offset_s,
            StampClock::Source => t_s,
        }
    }

    /// The monotonic time (s) of a message stamped `stamp_s` on the system clock, for the
    /// controller, which compares every stamp with its own clock: now minus the message's
    /// age on the system clock.
    pub fn monotonic_of(&self, stamp_s: f64) -> f64 {
        tacflow_io::monotonic_s() - (system_s() - stamp_s)
    }
}

/// A header stamped `stamp_s` (s) in `frame_id`.
pub fn header(stamp_s: f64, frame_id: &str) -> Header {
    Header {
        stamp: Time::from_seconds(stamp_s).unwrap_or_default(),
        frame_id: frame_id.to_string(),
    }
}

/// The inputs a node could not use: counted by kind, each kind logged once on stderr.
#[derive(Debug, Default)]
pub struct Problems {
    counts: BTreeMap<&'static str, u64>,
    last: String,
}

impl Problems {
    /// Counts one problem of `kind`, logging the first of each kind.
    pub fn note(&mut self, kind: &'static str, what: impl Into<String>) {
        let what = what.into();
        let n = self.counts.entry(kind).or_insert(0);
        if *n == 0 {
            eprintln!("tacflow-ros2: {kind}: {what} (further ones are counted in the state topic)");
        }
        *n += 1;
        self.last = what;
    }

    /// The counts by kind.
    pub fn counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.counts
    }

    /// The node's state message.
    pub fn state(&self, node: &str, stamp_s: f64, taken: u64, published: u64) -> NodeState {
        NodeState {
            header: header(stamp_s, node),
            node: node.to_string(),
            taken,
            published,
            problem_kinds: self.counts.keys().map(|k| k.to_string()).collect(),
            problem_counts: self.counts.values().copied().collect(),
            last_problem: self.last.clone(),
        }
    }
}

/// Latencies of published messages, ms, for the summary a node prints when it stops.
#[derive(Debug, Default)]
pub struct Latencies(Vec<f64>);

/// Messages left out of the steady-state figures: the first second at 25 frames/s, which
/// holds the reference's calibration and the frames queued behind it.
pub const WARM_UP_MESSAGES: usize = 25;

impl Latencies {
    /// Adds one, ms.
    pub fn push(&mut self, ms: f64) {
        if ms.is_finite() {
            self.0.push(ms);
        }
    }

    /// `p50, p99 and max of N` in ms over every message, then over those after the first
    /// [`WARM_UP_MESSAGES`]; or `no message`.
    pub fn summary(&self) -> String {
        let stats = |v: &[f64]| {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
            format!(
                "p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms over {} messages",
                at(0.5),
                at(0.99),
                v[v.len() - 1],
                v.len()
            )
        };
        match self.0.len() {
            0 => "no message".into(),
            n if n > WARM_UP_MESSAGES => format!(
                "{}; after the first {WARM_UP_MESSAGES}: {}",
                stats(&self.0),
                stats(&self.0[WARM_UP_MESSAGES..])
            ),
            _ => stats(&self.0),
        }
    }
}
