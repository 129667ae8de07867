//! `tacflow-ros2`: tacflow's ROS 2 nodes on pure-Rust DDS (ros2-client), no ROS installation
//! needed to build or run them.
//!
//! - `sensor`: frames from any tacflow source, or from a subscribed `CompressedImage` /
//!   `Image` topic, tracked against their reference; `tacflow_msgs/msg/TactileFeatures` on
//!   `NS/features` per frame (optionally `NS/markers` and `NS/annotated/compressed`).
//! - `pair`: two sensors' features paired by stamp; `tacflow_msgs/msg/PairFeatures` on
//!   `NS/pair`.
//! - `place`: the placing controller (tacflow-control) on `PairFeatures`, the wrist wrench
//!   and the end-effector pose; `TwistStamped` commands, the gripper and its state.
//!
//! Each node is a thin face: its flags (and a ROS 2 parameter file, `--params`) become a
//! validated configuration, then the shared run layer and tacflow-control do the work.

mod node;
mod pair;
mod params;
mod place;
mod sensor;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "tacflow-ros2",
    version,
    about = "tacflow's ROS 2 nodes: tactile features, pair features, the placing controller",
    args_override_self = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// One tactile sensor: TactileFeatures per frame on NS/features.
    Sensor(sensor::SensorArgs),
    /// Two sensors' features paired by stamp: PairFeatures on NS/pair.
    Pair(pair::PairArgs),
    /// The placing controller: TwistStamped on NS/cmd_twist from PairFeatures or a wrench.
    Place(place::PlaceArgs),
}

fn main() -> ExitCode {
    let argv = match params::expand(std::env::args_os().collect()) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("tacflow-ros2: error: {e:#}");
            return ExitCode::FAILURE;
        }
    };
    let cli = Cli::parse_from(argv);
    let result = match cli.command {
        Command::Sensor(a) => sensor::run(a),
        Command::Pair(a) => pair::run(a),
        Command::Place(a) => place::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "tacflow-ros2: error: {}",
                tacflow_run::error_chain(e.as_ref())
            );
            ExitCode::FAILURE
        }
    }
}
