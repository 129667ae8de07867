//! `tacflow-ros2 place`: the placing controller (tacflow-control) as a ROS 2 node. It takes
//! `tacflow_msgs/msg/PairFeatures` (NS/pair), the wrist F/T sensor's
//! `geometry_msgs/msg/WrenchStamped` (NS/wrench) and the end-effector pose in the base frame,
//! `geometry_msgs/msg/PoseStamped` (NS/ee_pose), steps the controller at `--rate-hz`, and
//! publishes `geometry_msgs/msg/TwistStamped` (NS/cmd_twist, base frame, m/s and rad/s), the
//! gripper command `std_msgs/msg/Bool` (NS/gripper_open) and
//! `tacflow_msgs/msg/PlacingState` (NS/state).
//!
//! The controller refuses what it cannot trust: a stale, out-of-order, frozen or implausible
//! input, a non-unit pose, a non-finite number is a Fault (zero twist, latched), never motion;
//! so is no pose or wrench at all within `--input-timeout-s` of the start. Each message's
//! stamp (system clock, as ROS 2 stamps) is mapped onto the node's monotonic clock by its age,
//! so the controller's staleness checks see how old the data really is.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::Result;
use clap::{Args, ValueEnum};
use nalgebra::{Quaternion, UnitQuaternion};
use tacflow::PairFeatures as CorePair;
use tacflow_control::{
    FtSensor, FtWrenchSource, PlacingConfig, PlacingController, Rot, StepInputs, TactileSample,
    TactileWrenchSource, Wrench, WrenchSource, V3,
};
use tacflow_msgs::geometry_msgs::{PoseStamped, Twist, TwistStamped, Vector3, WrenchStamped};
use tacflow_msgs::std_msgs::Bool;
use tacflow_msgs::tactile::{PairFeatures, PlacingState};

use crate::node::{
    header, reliable_qos, stop_flag, stopped, system_s, topic_name, Problems, RosNode, StampClock,
    Stamps,
};

/// Which wrench drives the admittance law.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum SourceArg {
    /// Curl and Diff of the two tactile sensors (the paper's method).
    #[default]
    Tactile,
    /// The wrist F/T sensor's torques (the baseline).
    Ft,
}

#[derive(Debug, Args)]
pub struct PlaceArgs {
    /// The namespace of the inputs and outputs (NS/pair, NS/wrench, NS/ee_pose in; NS/cmd_twist,
    /// NS/gripper_open, NS/state out).
    #[arg(long, default_value = "/tacflow")]
    namespace: String,
    /// The wrench source of the admittance law.
    #[arg(long, value_enum, default_value_t)]
    source: SourceArg,
    /// Control rate, Hz (the paper's 200 Hz).
    #[arg(long, default_value_t = 200.0, value_parser = positive)]
    rate_hz: f64,
    /// A fault when no pose or no wrench has arrived this long after the start, s.
    #[arg(long, default_value_t = 1.0, value_parser = positive)]
    input_timeout_s: f64,
    /// Stop after this many seconds (default: until SIGINT).
    #[arg(long, value_parser = positive)]
    duration_s: Option<f64>,
    /// The header frame_id of the commands (the robot's base frame).
    #[arg(long, default_value = "base_link")]
    frame_id: String,
    /// Stop (a latched fault) when either sensor reports gross slip in Descend or Place: the
    /// object slides in the grasp (tacflow-control's `stop_on_gross_slip`; off by default, as
    /// in the paper's sequence).
    #[arg(long)]
    stop_on_gross_slip: bool,
}

fn positive(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("a positive number, not {s:?}")),
    }
}

/// The newest inputs, each with its stamp on the node's monotonic clock.
#[derive(Default)]
struct Latest {
    pose: Option<(UnitQuaternion<f64>, f64)>,
    wrench: Option<(Wrench<FtSensor>, f64)>,
    pair: Option<TactileSample>,
    /// Stamps (system clock, s) of the newest message of each input, to refuse an older one.
    newest: BTreeMap<&'static str, f64>,
}

pub fn run(a: PlaceArgs) -> Result<()> {
    match a.source {
        SourceArg::Tactile => run_with(&a, TactileWrenchSource::default()),
        SourceArg::Ft => run_with(&a, FtWrenchSource::default()),
    }
}

fn v3<F: tacflow_control::Frame>(v: &V3<F>) -> Vector3 {
    Vector3 {
        x: v.x(),
        y: v.y(),
        z: v.z(),
    }
}

fn run_with<S: WrenchSource>(a: &PlaceArgs, source: S) -> Result<()> {
    let stop = stop_flag()?;
    let config = PlacingConfig {
        stop_on_gross_slip: a.stop_on_gross_slip,
        ..PlacingConfig::default()
    };
    let mut controller = PlacingController::new(config, source)?;
    let mut ros = RosNode::new(&a.namespace, "tacflow_place")?;
    let ns = &a.namespace;
    let pair_sub = ros.subscription::<PairFeatures>(&topic_name(ns, "pair")?, &reliable_qos())?;
    let wrench_sub =
        ros.subscription::<WrenchStamped>(&topic_name(ns, "wrench")?, &reliable_qos())?;
    let pose_sub = ros.subscription::<PoseStamped>(&topic_name(ns, "ee_pose")?, &reliable_qos())?;
    let twist_pub =
        ros.publisher::<TwistStamped>(&topic_name(ns, "cmd_twist")?, &reliable_qos())?;
    let gripper_pub = ros.publisher::<Bool>(&topic_name(ns, "gripper_open")?, &reliable_qos())?;
    let state_pub = ros.publisher::<PlacingState>(&topic_name(ns, "state")?, &reliable_qos())?;
    let stamps = Stamps::new(StampClock::System);
    let period = Duration::from_secs_f64(1.0 / a.rate_hz);
    let start = Instant::now();
    let mut latest = Latest::default();
    let mut refused = Problems::default();
    let mut steps = 0u64;
    let mut no_input_fault: Option<String> = None;
    let mut next = Instant::now();
    eprintln!("tacflow-ros2 place: {ns}/pair, {ns}/wrench, {ns}/ee_pose -> {ns}/cmd_twist");
    while !stopped(&stop)
        && a.duration_s
            .is_none_or(|d| start.elapsed().as_secs_f64() < d)
    {
        // Take everything that arrived since the last step.
        while let Ok(Some((m, _))) = pose_sub.take() {
            let t = m.header.stamp.seconds();
            if newer(&mut latest.newest, "pose", t) {
                let o = m.pose.orientation;
                // Not normalised: the controller refuses a non-unit quaternion.
                let q = UnitQuaternion::new_unchecked(Quaternion::new(o.w, o.x, o.y, o.z));
                latest.pose = Some((q, stamps.monotonic_of(t)));
            } else {
                refused.note(
                    "out_of_order",
                    format!("a pose stamped {t} s after a newer one"),
                );
            }
        }
        while let Ok(Some((m, _))) = wrench_sub.take() {
            let t = m.header.stamp.seconds();
            if newer(&mut latest.newest, "wrench", t) {
                let w = m.wrench;
                latest.wrench = Some((
                    Wrench::new(
                        V3::new(w.force.x, w.force.y, w.force.z),
                        V3::new(w.torque.x, w.torque.y, w.torque.z),
                    ),
                    stamps.monotonic_of(t),
                ));
            } else {
                refused.note(
                    "out_of_order",
                    format!("a wrench stamped {t} s after a newer one"),
                );
            }
        }
        loop {
            match pair_sub.take() {
                Ok(Some((m, _))) => {
                    let known = |v: f32| (!v.is_nan()).then_some(v);
                    latest.pair = Some(TactileSample {
                        pair: CorePair {
                            diff_px: known(m.diff_px),
                            curl: known(m.curl),
                            curl_first: known(m.curl_left),
                            curl_second: known(m.curl_right),
                        },
                        frames_clear: m.flags_left.is_empty() && m.flags_right.is_empty(),
                        captured_s: stamps.monotonic_of(m.header.stamp.seconds()),
                        gross_slip: m.gross_slip_left || m.gross_slip_right,
                    });
                }
                Ok(None) => break,
                Err(e) => refused.note("malformed", format!("a PairFeatures payload: {e:?}")),
            }
        }
        let now = tacflow_io::monotonic_s();
        let (twist, open, state, fault) = match (&latest.pose, &latest.wrench, &no_input_fault) {
            (_, _, Some(f)) => (Twist::default(), false, "fault".to_string(), f.clone()),
            (Some((q, _)), Some((w, w_s)), None) => {
                let inputs = StepInputs {
                    time_s: now,
                    ee_in_base: Rot::from_quaternion(*q),
                    ft_raw: *w,
                    ft_stamp_s: *w_s,
                    tactile: latest.pair.take(),
                };
                let c = controller.step(&inputs);
                if let Some(r) = &c.refused {
                    refused.note(refusal_kind(r), r.to_string());
                }
                let t = Twist {
                    linear: v3(&c.twist_base.linear),
                    angular: v3(&c.twist_base.angular),
                };
                let fault = c.stop.map(|s| s.to_string()).unwrap_or_default();
                (t, c.open_gripper, c.state.as_str().to_string(), fault)
            }
            _ => {
                if start.elapsed().as_secs_f64() >= a.input_timeout_s {
                    let missing = match (&latest.pose, &latest.wrench) {
                        (None, None) => "no pose and no wrench",
                        (None, _) => "no pose",
                        _ => "no wrench",
                    };
                    let f = format!("{missing} within {} s of the start", a.input_timeout_s);
                    refused.note("no_input", f.clone());
                    no_input_fault = Some(f.clone());
                    (Twist::default(), false, "fault".into(), f)
                } else {
                    (Twist::default(), false, "hold".into(), String::new())
                }
            }
        };
        let stamp = system_s();
        twist_pub
            .publish(TwistStamped {
                header: header(stamp, &a.frame_id),
                twist,
            })
            .map_err(|e| anyhow::anyhow!("publishing the twist: {e:?}"))?;
        let _ = gripper_pub.publish(Bool { data: open });
        steps += 1;
        let _ = state_pub.publish(PlacingState {
            header: header(stamp, &a.frame_id),
            state,
            fault,
            refused_kinds: refused.counts().keys().map(|k| k.to_string()).collect(),
            refused_counts: refused.counts().values().copied().collect(),
            steps,
        });
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    // The last command is a standstill.
    let _ = twist_pub.publish(TwistStamped {
        header: header(system_s(), &a.frame_id),
        twist: Twist::default(),
    });
    crate::node::linger();
    eprintln!(
        "tacflow-ros2 place: {steps} steps; refused: {:?}",
        refused.counts()
    );
    Ok(())
}

/// Whether `t` (s) is newer than the newest stamp of `input` so far (then it becomes it).
fn newer(newest: &mut BTreeMap<&'static str, f64>, input: &'static str, t: f64) -> bool {
    match newest.get(input) {
        Some(&n) if t <= n => false,
        _ => {
            newest.insert(input, t);
            true
        }
    }
}

/// The state topic's name of a refusal's kind.
fn refusal_kind(r: &tacflow_control::SampleRefusal) -> &'static str {
    use tacflow_control::SampleRefusal as R;
    match r {
        R::FromTheFuture { .. } => "from_the_future",
        R::Stale { .. } => "stale",
        R::OutOfOrder { .. } => "out_of_order",
        R::NotUsable => "not_usable",
        R::Implausible { .. } => "implausible",
        R::Frozen { .. } => "frozen",
    }
}
