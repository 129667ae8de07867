//! `builtin_interfaces/Time`, `std_msgs/Header` and `std_msgs/Bool`.

use serde::{Deserialize, Serialize};

use crate::schema::message;

/// `builtin_interfaces/msg/Time`: a time as whole seconds and nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, below 1e9.
    pub nanosec: u32,
}
message!(
    Time,
    "builtin_interfaces/msg/Time",
    "msg/builtin_interfaces/Time.msg",
    []
);

/// Nanoseconds in a second.
const NS_PER_S: f64 = 1e9;

impl Time {
    /// `seconds` (s, on tacflow's monotonic clock or any other), to the nearest nanosecond;
    /// `None` when it is not finite or outside what `sec` holds (i32 seconds).
    pub fn from_seconds(seconds: f64) -> Option<Time> {
        if !seconds.is_finite() {
            return None;
        }
        let total_ns = (seconds * NS_PER_S).round();
        let sec = (total_ns / NS_PER_S).floor();
        if sec < f64::from(i32::MIN) || sec > f64::from(i32::MAX) {
            return None;
        }
        // Whole nanoseconds: exact for any time a sensor stamps (below 2^53 ns, 104 days).
        let nanosec = (total_ns - sec * NS_PER_S).clamp(0.0, NS_PER_S - 1.0);
        Some(Time {
            sec: sec as i32,
            nanosec: nanosec as u32,
        })
    }

    /// The time in seconds: the nanoseconds divided once, so that a time stamped from
    /// seconds with at most 9 decimals ([`Time::from_seconds`]) gives back the same `f64`.
    pub fn seconds(&self) -> f64 {
        self.nanoseconds() as f64 / NS_PER_S
    }

    /// The time in nanoseconds (negative before 0), as MCAP's log times hold them when
    /// non-negative.
    pub fn nanoseconds(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// The time of `ns` nanoseconds; `None` beyond i32 seconds.
    pub fn from_nanoseconds(ns: u64) -> Option<Time> {
        let sec = i32::try_from(ns / 1_000_000_000).ok()?;
        Some(Time {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        })
    }
}

/// `std_msgs/msg/Header`: when and in which frame a message's data was taken.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// The data's time (tacflow: the frame's capture time).
    pub stamp: Time,
    /// The coordinate frame (tacflow: the sensor).
    pub frame_id: String,
}
message!(
    Header,
    "std_msgs/msg/Header",
    "msg/std_msgs/Header.msg",
    [Time]
);

/// `std_msgs/msg/Bool`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Bool {
    /// The value.
    pub data: bool,
}
message!(Bool, "std_msgs/msg/Bool", "msg/std_msgs/Bool.msg", []);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_round_trip_to_the_nanosecond() {
        for s in [0.0, 0.04, 1.36, 1.64, 12.5, 86_400.123_456_789, 2e9] {
            let t = Time::from_seconds(s).unwrap();
            assert!(t.nanosec < 1_000_000_000);
            assert_eq!(t.seconds(), s, "{t:?}");
        }
        // Every frame time of a 25 frames/s recording comes back exactly.
        for k in 0..100_000u32 {
            let s = f64::from(k) / 25.0;
            assert_eq!(Time::from_seconds(s).unwrap().seconds(), s);
        }
        assert_eq!(
            Time::from_seconds(1.999_999_999_9),
            Some(Time { sec: 2, nanosec: 0 })
        );
        assert_eq!(Time::from_seconds(f64::NAN), None);
        assert_eq!(Time::from_seconds(3e9), None);
        assert_eq!(
            Time::from_nanoseconds(1_500_000_000),
            Some(Time {
                sec: 1,
                nanosec: 500_000_000
            })
        );
        assert_eq!(Time::from_nanoseconds(u64::MAX), None);
    }
}
