//! The per-frame stages in pipeline order, written once: both backends run them by walking
//! [`Stage::ALL`] (`src/cpu/pipeline.rs`, `src/gpu/pipeline.rs`), and each has a WGSL shader
//! (`shaders/<stage>.wgsl`), its host code (`src/gpu/<stage>.rs`) and its CPU twin
//! (`src/cpu/<stage>.rs`).

/// One per-frame stage. The order of the variants is the pipeline's: a stage reads what the
/// ones before it wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    /// Background subtraction and smoothing (`preprocess`).
    Preprocess,
    /// Dot candidates and centroids (`detect`).
    Detect,
    /// Marker-to-dot matching (`match_dots`).
    Match,
    /// Per-marker displacement gradient, curl and divergence (`field`).
    Field,
    /// The frame means and counts (`reduce`).
    Reduce,
    /// The contact mask and its moments (`contact`): reads the frame and the preprocess
    /// stage's smoothed darkness, independent of the markers, so a second match of a frame
    /// (which ends at [`Stage::Reduce`]) keeps it.
    Contact,
}

impl Stage {
    /// Every stage, in pipeline order.
    pub const ALL: [Stage; 6] = [
        Stage::Preprocess,
        Stage::Detect,
        Stage::Match,
        Stage::Field,
        Stage::Reduce,
        Stage::Contact,
    ];

    /// The last stage of a full run.
    pub const LAST: Stage = Stage::Contact;

    /// The stages from `first` to `last`, both included, in pipeline order.
    pub(crate) fn range(first: Stage, last: Stage) -> impl Iterator<Item = Stage> {
        Stage::ALL
            .into_iter()
            .filter(move |&s| first <= s && s <= last)
    }
}
