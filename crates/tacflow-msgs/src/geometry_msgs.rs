//! The `geometry_msgs` of the placing controller node: the wrist F/T wrench and the
//! end-effector pose it reads, the twist it commands. SI units: m, m/s, rad/s, N, N m.

use serde::{Deserialize, Serialize};

use crate::schema::message;
use crate::std_msgs::Header;

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}
message!(
    Vector3,
    "geometry_msgs/msg/Vector3",
    "msg/geometry_msgs/Vector3.msg",
    []
);

/// `geometry_msgs/msg/Point`, m.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}
message!(
    Point,
    "geometry_msgs/msg/Point",
    "msg/geometry_msgs/Point.msg",
    []
);

/// `geometry_msgs/msg/Quaternion`: a rotation, `w` the scalar part.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w (the scalar part).
    pub w: f64,
}
message!(
    Quaternion,
    "geometry_msgs/msg/Quaternion",
    "msg/geometry_msgs/Quaternion.msg",
    []
);

impl Default for Quaternion {
    /// The identity, as the `.msg` file's defaults.
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}
message!(
    Pose,
    "geometry_msgs/msg/Pose",
    "msg/geometry_msgs/Pose.msg",
    [Point, Quaternion]
);

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// stamp: when the pose was measured; frame_id: the frame it is in (the robot's base).
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}
message!(
    PoseStamped,
    "geometry_msgs/msg/PoseStamped",
    "msg/geometry_msgs/PoseStamped.msg",
    [Header, Pose]
);

/// `geometry_msgs/msg/Twist`: m/s and rad/s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}
message!(
    Twist,
    "geometry_msgs/msg/Twist",
    "msg/geometry_msgs/Twist.msg",
    [Vector3]
);

/// `geometry_msgs/msg/TwistStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    /// stamp: the command's time; frame_id: the frame of the twist.
    pub header: Header,
    /// The twist.
    pub twist: Twist,
}
message!(
    TwistStamped,
    "geometry_msgs/msg/TwistStamped",
    "msg/geometry_msgs/TwistStamped.msg",
    [Header, Twist]
);

/// `geometry_msgs/msg/Wrench`: N and N m.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3,
    /// Torque, N m.
    pub torque: Vector3,
}
message!(
    Wrench,
    "geometry_msgs/msg/Wrench",
    "msg/geometry_msgs/Wrench.msg",
    [Vector3]
);

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchStamped {
    /// stamp: when the wrench was measured; frame_id: the F/T sensor's frame.
    pub header: Header,
    /// The wrench.
    pub wrench: Wrench,
}
message!(
    WrenchStamped,
    "geometry_msgs/msg/WrenchStamped",
    "msg/geometry_msgs/WrenchStamped.msg",
    [Header, Wrench]
);
