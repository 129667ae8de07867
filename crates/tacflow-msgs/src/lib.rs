//! # tacflow-msgs
//!
//! The ROS 2 messages of tacflow as Rust types: its own package `tacflow_msgs`
//! (`ros/tacflow_msgs/msg/*.msg`, which a ROS user builds with colcon) and the standard
//! messages it reads and writes (`std_msgs/Header`, `sensor_msgs/CompressedImage` and `Image`,
//! the `geometry_msgs` of the placing controller). One encoding serves every face: the CDR
//! of ROS 2 ([`encode`], [`decode`]), the payload of an MCAP recording's messages and of the
//! `tacflow-ros2` nodes' topics, and one schema text per type ([`Message::schema`], the
//! `ros2msg` schema of MCAP).
//!
//! The field order, names and types of every struct here are those of its `.msg` file: the CDR
//! of a struct is its fields in order, without names, so that is what a C++ or Python node
//! built from the package reads. A test parses the `.msg` files and checks each type against
//! them, field by field.
//!
//! ```
//! use tacflow_msgs::{decode, encode, sensor_msgs::CompressedImage, std_msgs::Header, Time};
//!
//! let image = CompressedImage {
//!     header: Header { stamp: Time::from_seconds(12.5).unwrap(), frame_id: "gel0".into() },
//!     format: "jpeg".into(),
//!     data: vec![0xFF, 0xD8, 0xFF, 0xD9],
//! };
//! let bytes = encode(&image).unwrap();
//! assert_eq!(&bytes[..4], &[0, 1, 0, 0]); // CDR, little-endian
//! assert_eq!(decode::<CompressedImage>(&bytes).unwrap(), image);
//! ```
//!
//! # Units and conventions
//! Stamps are seconds on the sensor's monotonic clock (tacflow's `timestamp_s`), split into
//! whole seconds and nanoseconds as `builtin_interfaces/Time` holds them. Displacements are in
//! the tactile sensor frame, x right, z up, px of the input frame (or mm of gel where named).
//! A value unknown for a frame is NaN in a message (ROS messages have no optional fields);
//! the frame's `flags` say why.

mod cdr;
mod convert;
pub mod geometry_msgs;
mod schema;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tactile;

pub use cdr::{decode, encode, MsgError, CDR_BE, CDR_LE};
pub use convert::{features_of_record, header, marker_field_of_frame, pair_message};
pub use schema::Message;
pub use std_msgs::Time;
