//! The shader registry: every WGSL file of `shaders/`, loaded with `include_str!` from here only.
//!
//! A stage's module is `common.wgsl` (the struct mirrors of [`crate::params`] and the constants)
//! followed by the stage's own file; [`ShaderStage::compose`] builds it. `tests/shaders.rs`
//! validates every composed module with naga and checks that each listed entry point exists.

/// Structs and constants shared by every stage. Keep in sync with `src/params.rs`.
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");

/// One WGSL file of a pipeline stage and the entry points the host dispatches.
#[derive(Clone, Copy, Debug)]
pub struct ShaderStage {
    /// The stage's name, also the name of its CPU twin in `src/cpu/`.
    pub name: &'static str,
    /// The file's text, without `common.wgsl`.
    pub source: &'static str,
    /// Compute entry points, in dispatch order.
    pub entry_points: &'static [&'static str],
}

impl ShaderStage {
    /// The complete module: `common.wgsl`, then the stage file.
    pub fn compose(&self) -> String {
        let mut s = String::with_capacity(COMMON.len() + self.source.len() + 64);
        s.push_str(COMMON);
        s.push_str("\n// ---- ");
        s.push_str(self.name);
        s.push_str(".wgsl ----\n");
        s.push_str(self.source);
        s
    }
}

/// `shaders/preprocess.wgsl`.
pub const PREPROCESS: ShaderStage = ShaderStage {
    name: "preprocess",
    source: include_str!("../../shaders/preprocess.wgsl"),
    entry_points: &[
        "downscale_intensity",
        "background_rows",
        "background_cols_darkness",
        "smooth_rows",
        "smooth_cols",
    ],
};

/// `shaders/detect.wgsl`.
pub const DETECT: ShaderStage = ShaderStage {
    name: "detect",
    source: include_str!("../../shaders/detect.wgsl"),
    entry_points: &[
        "mark_candidates",
        "count_row_candidates",
        "scan_rows",
        "scatter_candidates",
        "measure_dots",
    ],
};

/// `shaders/match_dots.wgsl`.
pub const MATCH_DOTS: ShaderStage = ShaderStage {
    name: "match_dots",
    source: include_str!("../../shaders/match_dots.wgsl"),
    entry_points: &[
        "reset_markers",
        "reset_dots",
        "nearest_dot_per_marker",
        "nearest_marker_per_dot",
        "resolve_mutual",
        "fit_affine",
        "predict_affine",
        "nearest_dot_per_marker_affine",
        "nearest_marker_per_dot_affine",
    ],
};

/// `shaders/field.wgsl`.
pub const FIELD: ShaderStage = ShaderStage {
    name: "field",
    source: include_str!("../../shaders/field.wgsl"),
    entry_points: &["field"],
};

/// `shaders/reduce.wgsl`.
pub const REDUCE: ShaderStage = ShaderStage {
    name: "reduce",
    source: include_str!("../../shaders/reduce.wgsl"),
    entry_points: &["reduce"],
};

/// Every stage, in pipeline order.
pub const ALL: [ShaderStage; 5] = [PREPROCESS, DETECT, MATCH_DOTS, FIELD, REDUCE];
