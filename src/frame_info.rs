//! [`FrameInfo`]: where a frame came from and when, as every frame source states it. The type is
//! written once here, below the sources (`tacflow-io`), the run layer (`tacflow-run`), the
//! feature rows ([`crate::FeatureRecord`]) and the Python package's `meta`, so that the five
//! fields have one definition and one set of units.

/// Where and when a frame was captured. Times are seconds on one monotonic clock per process
/// (`tacflow_io::monotonic_s`: `std::time::Instant`, CLOCK_MONOTONIC on Linux).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameInfo {
    /// The file, or `SOURCE#SEQUENCE` for a frame of a stream.
    pub name: String,
    /// Position in the source's stream, from 0; frames lost before it leave a hole.
    pub sequence: u64,
    /// Capture time, s: when a camera's buffer was dequeued, the recorded time for a replayed
    /// recording, the frame's presentation time for a video file, the read time for image
    /// files and pipes.
    pub timestamp_s: f64,
    /// When this process received the frame's bytes, s (equal to `timestamp_s` for a camera);
    /// latency is measured from here.
    pub received_s: f64,
    /// Frames lost right before this one: unreadable, dropped by a live queue, or missed while
    /// a camera was away.
    pub dropped_before: u64,
}

impl FrameInfo {
    /// Milliseconds from this frame's receipt (`received_s`) to `now_s`, on the same clock.
    pub fn latency_ms(&self, now_s: f64) -> f64 {
        (now_s - self.received_s) * 1e3
    }
}
