//! [`FrameStream`]: a source's frames one at a time, with what was lost before each, for the
//! faces that hand frames on themselves (Python's `tacflow.open`, a ROS 2 sensor node) rather
//! than running the tracker here.

use std::time::{Duration, Instant};

use tacflow_io::{Frame, Item, Polled, Source};

use crate::error::Result;
use crate::spec::SourceSpec;

/// A frame that a [`FrameStream`] gives, with the frames skipped right before it.
#[derive(Debug)]
pub struct StreamFrame {
    /// The frame.
    pub frame: Frame,
    /// `(sequence, reason)` of each frame skipped right before this one (unreadable,
    /// truncated, of another size; never half-decoded).
    pub skipped_before: Vec<(u64, String)>,
}

/// What [`FrameStream::next_frame_within`] found.
#[derive(Debug)]
pub enum StreamPoll {
    /// The next frame, or the error that ended the stream.
    Frame(Result<StreamFrame>),
    /// The stream has ended (or was closed).
    End,
    /// No frame within the wait; ask again.
    Pending,
}

/// An opened [`SourceSpec`], read frame by frame, its losses recorded (`skipped`, `gaps`). An
/// error ends it (as tacflow-io ends a source after one), and so does [`FrameStream::close`].
pub struct FrameStream {
    source: Option<Source>,
    description: String,
    notes: Vec<String>,
    live: bool,
    fps: Option<f64>,
    skipped: Vec<(u64, String)>,
    gaps: Vec<(f64, String)>,
    /// The frames skipped since the last frame given, for the next one's `skipped_before`.
    skipped_before: Vec<(u64, String)>,
    left: Option<usize>,
    /// [`FrameStream::close`] was called (an ended stream is not closed).
    closed: bool,
}

impl FrameStream {
    /// Opens `spec`: every path checked first ([`SourceSpec::check_paths_exist`]), image
    /// folders and patterns listed so that the stream knows its length.
    pub fn open(mut spec: SourceSpec) -> Result<Self> {
        spec.validate()?;
        spec.check_paths_exist()?;
        let left = spec.list_images()?;
        let source = spec.open()?;
        Ok(Self {
            description: source.description().to_string(),
            notes: source.notes().to_vec(),
            live: source.is_live(),
            fps: source.fps(),
            source: Some(source),
            skipped: Vec::new(),
            gaps: Vec::new(),
            skipped_before: Vec::new(),
            left,
            closed: false,
        })
    }

    /// The next frame; None at the end, after an error or after [`Self::close`].
    pub fn next_frame(&mut self) -> Option<Result<StreamFrame>> {
        match self.next_frame_within(Duration::MAX) {
            StreamPoll::Frame(frame) => Some(frame),
            // Duration::MAX never passes, so `Pending` does not come.
            StreamPoll::End | StreamPoll::Pending => None,
        }
    }

    /// The next frame, waiting at most `wait` for it: [`StreamPoll::Pending`] when none came
    /// (the frames skipped meanwhile are kept for the frame that comes), so that a face can
    /// answer a Ctrl-C or a `close` from another thread between waits (Python's `next`).
    pub fn next_frame_within(&mut self, wait: Duration) -> StreamPoll {
        let Some(source) = self.source.as_mut() else {
            return StreamPoll::End;
        };
        let deadline = Instant::now().checked_add(wait);
        loop {
            let left = match deadline {
                None => Duration::MAX,
                Some(d) => d.saturating_duration_since(Instant::now()),
            };
            let item = match source.next_within(left) {
                Polled::Pending => return StreamPoll::Pending,
                Polled::End => {
                    self.source = None;
                    return StreamPoll::End;
                }
                Polled::Item(Err(e)) => {
                    self.source = None;
                    return StreamPoll::Frame(Err(e.into()));
                }
                Polled::Item(Ok(item)) => item,
            };
            match item {
                Item::Frame(frame) => {
                    self.left = self.left.map(|n| n.saturating_sub(1));
                    return StreamPoll::Frame(Ok(StreamFrame {
                        frame,
                        skipped_before: std::mem::take(&mut self.skipped_before),
                    }));
                }
                Item::Skipped { sequence, reason } => {
                    self.skipped.push((sequence, reason.clone()));
                    self.skipped_before.push((sequence, reason));
                }
                Item::Gap { gap_s, reason } => self.gaps.push((gap_s, reason)),
            }
        }
    }

    /// Stops the source now (ends an `ffmpeg` process, releases a camera); the stream is
    /// closed ([`Self::is_closed`]).
    pub fn close(&mut self) {
        self.source = None;
        self.closed = true;
    }

    /// Whether [`Self::close`] was called.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// `(sequence, reason)` of every frame skipped so far.
    pub fn skipped(&self) -> &[(u64, String)] {
        &self.skipped
    }

    /// `(gap_s, reason)` of every interruption so far (a camera away and back), gap in s.
    pub fn gaps(&self) -> &[(f64, String)] {
        &self.gaps
    }

    /// Frames left, when the source knows (image files).
    pub fn left(&self) -> Option<usize> {
        self.left
    }

    /// What the source reads, for messages.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Remarks on how the source was read, known when it was opened (a recording without its
    /// index, found by scanning; a header that disagrees with the index).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Whether frames come from a live camera.
    pub fn is_live(&self) -> bool {
        self.live
    }

    /// Nominal frame rate, frames/s, when the source states one.
    pub fn fps(&self) -> Option<f64> {
        self.fps
    }
}
