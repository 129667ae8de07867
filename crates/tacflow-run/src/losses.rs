//! Loss accounting: the frames a source skipped and the gaps it had, counted and worded once.

use tacflow_io::{Frame, Item};

use crate::error::Result;

/// What a sequence lost: frames skipped (unreadable, truncated, of another size) and gaps (a
/// camera away and back). Frames dropped by a live queue are counted on each frame instead
/// ([`tacflow::FrameInfo::dropped_before`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Losses {
    /// Frames skipped.
    pub skipped: u64,
    /// Gaps.
    pub gaps: u64,
}

impl Losses {
    /// Counts `item` when it is a loss (a frame counts nothing).
    pub fn count(&mut self, item: &Item) {
        match item {
            Item::Skipped { .. } => self.skipped += 1,
            Item::Gap { .. } => self.gaps += 1,
            Item::Frame(_) => {}
        }
    }

    /// The next frame of `source`; skipped frames and gaps before it are counted and handed to
    /// `on_loss` (a skipped frame or a gap, never a frame). None at the end of the stream.
    pub fn next_frame(
        &mut self,
        source: &mut dyn Iterator<Item = tacflow_io::Result<Item>>,
        on_loss: &mut dyn FnMut(&Item) -> Result<()>,
    ) -> Result<Option<Frame>> {
        loop {
            match source.next() {
                None => return Ok(None),
                Some(Err(e)) => return Err(e.into()),
                Some(Ok(Item::Frame(f))) => return Ok(Some(f)),
                Some(Ok(item)) => {
                    self.count(&item);
                    on_loss(&item)?;
                }
            }
        }
    }

    /// The closing note of a sequence that lost frames; None when it lost none.
    pub fn closing_note(&self, description: &str) -> Option<String> {
        (self.skipped > 0 || self.gaps > 0).then(|| {
            format!(
                "{} frame(s) skipped, {} gap(s) in {}",
                self.skipped, self.gaps, description
            )
        })
    }
}

/// The note of a skipped frame or a gap; None for a frame.
pub fn loss_note(item: &Item) -> Option<String> {
    match item {
        Item::Skipped { sequence, reason } => Some(format!("frame {sequence} skipped: {reason}")),
        Item::Gap { gap_s, reason } => Some(format!("no frames for {gap_s:.2} s: {reason}")),
        Item::Frame(_) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_are_counted_and_worded() {
        let mut l = Losses::default();
        let skipped = Item::Skipped {
            sequence: 3,
            reason: "truncated".into(),
        };
        l.count(&skipped);
        assert_eq!(
            loss_note(&skipped).as_deref(),
            Some("frame 3 skipped: truncated")
        );
        let gap = Item::Gap {
            gap_s: 1.234,
            reason: "unplugged".into(),
        };
        l.count(&gap);
        assert_eq!(
            loss_note(&gap).as_deref(),
            Some("no frames for 1.23 s: unplugged")
        );
        assert_eq!(
            l,
            Losses {
                skipped: 1,
                gaps: 1
            }
        );
        assert_eq!(
            l.closing_note("clip.avi").as_deref(),
            Some("1 frame(s) skipped, 1 gap(s) in clip.avi")
        );
        assert_eq!(Losses::default().closing_note("x"), None);
    }
}
