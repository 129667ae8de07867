//! `tacflow-ros2 pair`: two sensors' `TactileFeatures` paired by header stamp within
//! `--max-skew-ms`, published as `tacflow_msgs/msg/PairFeatures` on `NS/pair`: Diff (paper
//! eq. 4, left minus right, px and mm) and the pair's Curl, through the same
//! `tacflow::pair_features` as every other face.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use anyhow::Result;
use clap::Args;
use tacflow_msgs::tactile::{NodeState, PairFeatures, TactileFeatures};

use crate::node::{reliable_qos, stop_flag, stopped, topic_name, Latencies, Problems, RosNode};

/// Messages kept per side while waiting for a partner: 2.5 s at 25 frames/s, far more than
/// any skew worth pairing; older ones are dropped as unpaired.
const WAITING_PER_SIDE: usize = 64;
/// Seconds between two state messages.
const STATE_PERIOD: Duration = Duration::from_secs(1);
/// Sleep of the loop when neither side has a message waiting.
const IDLE_WAIT: Duration = Duration::from_millis(1);

#[derive(Debug, Args)]
pub struct PairArgs {
    /// The left sensor's (sensor 1's) namespace: its NS1/features.
    #[arg(long)]
    left: String,
    /// The right sensor's (sensor 2's) namespace: its NS2/features.
    #[arg(long)]
    right: String,
    /// This node's namespace: it publishes NS/pair and NS/state.
    #[arg(long, default_value = "/tacflow")]
    namespace: String,
    /// Largest stamp difference of a pair, ms.
    #[arg(long, default_value_t = 20.0, value_parser = non_negative)]
    max_skew_ms: f64,
    /// The right sensor faces the left one (a parallel gripper), so its curl is mirrored
    /// into the left's frame; `--mirror-right false` for sensors side by side.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    mirror_right: bool,
    /// The header frame_id of the pairs.
    #[arg(long, default_value = "tacflow_pair")]
    frame_id: String,
}

fn non_negative(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("a number of ms >= 0, not {s:?}")),
    }
}

/// The pairing: each side's messages waiting for a partner.
#[derive(Debug, Default)]
pub struct Pairer {
    left: VecDeque<TactileFeatures>,
    right: VecDeque<TactileFeatures>,
    /// Messages dropped without a partner.
    pub unpaired: u64,
}

/// Which sensor a message came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Sensor 1.
    Left,
    /// Sensor 2.
    Right,
}

impl Pairer {
    /// Adds `m` from `side`; returns the `(left, right)` pair it completes, the other side's
    /// message nearest in stamp within `max_skew_s`. Messages older than a pair are dropped
    /// (counted as unpaired): a pair is never made of a frame older than one already paired.
    pub fn push(
        &mut self,
        side: Side,
        m: TactileFeatures,
        max_skew_s: f64,
    ) -> Option<(TactileFeatures, TactileFeatures)> {
        let t = m.header.stamp.seconds();
        let (mine, other) = match side {
            Side::Left => (&mut self.left, &mut self.right),
            Side::Right => (&mut self.right, &mut self.left),
        };
        let best = other
            .iter()
            .enumerate()
            .map(|(i, o)| (i, (o.header.stamp.seconds() - t).abs()))
            .filter(|&(_, d)| d <= max_skew_s)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, _)) => {
                // The partner, and the other side's older messages, which can no longer pair.
                self.unpaired += i as u64;
                let partner = other.drain(..=i).next_back().expect("index i exists");
                self.unpaired += mine.len() as u64;
                mine.clear();
                Some(match side {
                    Side::Left => (m, partner),
                    Side::Right => (partner, m),
                })
            }
            None => {
                mine.push_back(m);
                while mine.len() > WAITING_PER_SIDE {
                    mine.pop_front();
                    self.unpaired += 1;
                }
                None
            }
        }
    }
}

pub fn run(a: PairArgs) -> Result<()> {
    let stop = stop_flag()?;
    let mut ros = RosNode::new(&a.namespace, "tacflow_pair")?;
    let left =
        ros.subscription::<TactileFeatures>(&topic_name(&a.left, "features")?, &reliable_qos())?;
    let right =
        ros.subscription::<TactileFeatures>(&topic_name(&a.right, "features")?, &reliable_qos())?;
    let pairs =
        ros.publisher::<PairFeatures>(&topic_name(&a.namespace, "pair")?, &reliable_qos())?;
    let state = ros.publisher::<NodeState>(&topic_name(&a.namespace, "state")?, &reliable_qos())?;
    let mut pairer = Pairer::default();
    let mut problems = Problems::default();
    let mut latencies = Latencies::default();
    let (mut taken, mut published) = (0u64, 0u64);
    let mut last_state = Instant::now();
    let max_skew_s = a.max_skew_ms * 1e-3;
    eprintln!(
        "tacflow-ros2 pair: {}/features + {}/features -> {}/pair",
        a.left, a.right, a.namespace
    );
    while !stopped(&stop) {
        let mut idle = true;
        for (side, sub) in [(Side::Left, &left), (Side::Right, &right)] {
            match sub.take() {
                Ok(Some((m, _))) => {
                    idle = false;
                    taken += 1;
                    let received = tacflow_io::monotonic_s();
                    let before = pairer.unpaired;
                    if let Some((l, r)) = pairer.push(side, m, max_skew_s) {
                        let p = tacflow_msgs::pair_message(&l, &r, a.mirror_right, &a.frame_id);
                        pairs
                            .publish(p)
                            .map_err(|e| anyhow::anyhow!("publishing a pair: {e:?}"))?;
                        published += 1;
                        latencies.push((tacflow_io::monotonic_s() - received) * 1e3);
                    }
                    for _ in before..pairer.unpaired {
                        problems.note("unpaired", "a frame had no partner within --max-skew-ms");
                    }
                }
                Ok(None) => {}
                Err(e) => {
                    idle = false;
                    problems.note("malformed", format!("{side:?} features: {e:?}"));
                }
            }
        }
        if last_state.elapsed() >= STATE_PERIOD {
            last_state = Instant::now();
            let _ =
                state.publish(problems.state("pair", crate::node::system_s(), taken, published));
        }
        if idle {
            std::thread::sleep(IDLE_WAIT);
        }
    }
    let _ = state.publish(problems.state("pair", crate::node::system_s(), taken, published));
    crate::node::linger();
    eprintln!(
        "tacflow-ros2 pair: {taken} messages taken, {published} pairs published; {}",
        latencies.summary()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: f64, seq: u64) -> TactileFeatures {
        TactileFeatures {
            header: tacflow_msgs::header(Some(t), "s"),
            sequence: seq,
            ..TactileFeatures::default()
        }
    }

    #[test]
    fn pairs_the_nearest_stamp_within_the_skew_and_drops_older_ones() {
        let mut p = Pairer::default();
        assert!(p.push(Side::Left, at(1.00, 0), 0.02).is_none());
        assert!(p.push(Side::Left, at(1.04, 1), 0.02).is_none());
        // 1.035 is within 20 ms of 1.04 only: left 0 can never pair now.
        let (l, r) = p.push(Side::Right, at(1.035, 7), 0.02).unwrap();
        assert_eq!((l.sequence, r.sequence), (1, 7));
        assert_eq!(p.unpaired, 1);
        // Too far apart: waits, and is dropped when the queue overflows.
        assert!(p.push(Side::Right, at(2.0, 8), 0.02).is_none());
        for k in 0..WAITING_PER_SIDE as u64 {
            assert!(p
                .push(Side::Right, at(3.0 + k as f64, 9 + k), 0.02)
                .is_none());
        }
        assert_eq!(p.unpaired, 2);
    }
}
