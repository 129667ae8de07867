//! The shader registry: every WGSL file of `shaders/`, loaded with `include_str!` from here only,
//! with the interface the host builds on: its compute entry points and its bindings.
//!
//! A stage's module is `common.wgsl` (the struct mirrors of [`crate::params`] and the constants)
//! followed by the stage's own file; [`ShaderStage::compose`] builds it. The host
//! (`src/gpu/<stage>.rs`) builds each bind group layout from [`ShaderStage::bindings`] and
//! dispatches the names of [`entry`]; the tests of this module validate every composed module
//! with naga and check both tables against it (entry points, binding numbers, names and access
//! modes).

/// Structs and constants shared by every stage. Keep in sync with `src/params.rs`.
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");

/// How a stage's shader declares one of its buffers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

/// One `@group(0) @binding(n)` buffer of a stage's shader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binding {
    /// The binding number `n`.
    pub binding: u32,
    /// How the shader declares it.
    pub access: Access,
    /// The WGSL variable's name (also the bind group entry the host must pass).
    pub name: &'static str,
}

const fn uniform(binding: u32, name: &'static str) -> Binding {
    Binding {
        binding,
        access: Access::Uniform,
        name,
    }
}

const fn read(binding: u32, name: &'static str) -> Binding {
    Binding {
        binding,
        access: Access::Read,
        name,
    }
}

const fn read_write(binding: u32, name: &'static str) -> Binding {
    Binding {
        binding,
        access: Access::ReadWrite,
        name,
    }
}

/// One WGSL file of a pipeline stage and its interface.
#[derive(Clone, Copy, Debug)]
pub struct ShaderStage {
    /// The stage's name, also the name of its CPU twin in `src/cpu/` and its host code in
    /// `src/gpu/`.
    pub name: &'static str,
    /// The file's text, without `common.wgsl`.
    pub source: &'static str,
    /// Compute entry points, in dispatch order.
    pub entry_points: &'static [&'static str],
    /// The buffers of its bind group (group 0), in binding order.
    pub bindings: &'static [Binding],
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

    /// Storage buffers (read or read-write) the stage binds.
    pub const fn storage_buffers(&self) -> u32 {
        let mut n = 0;
        let mut k = 0;
        while k < self.bindings.len() {
            if !matches!(self.bindings[k].access, Access::Uniform) {
                n += 1;
            }
            k += 1;
        }
        n
    }
}

/// The compute entry points of each stage, named once: the registry lists them and the host
/// dispatches them.
pub mod entry {
    /// `shaders/preprocess.wgsl`.
    pub mod preprocess {
        /// Block sums of R+G+B.
        pub const DOWNSCALE_INTENSITY: &str = "downscale_intensity";
        /// Horizontal box sums.
        pub const BACKGROUND_ROWS: &str = "background_rows";
        /// Vertical box sums and darkness.
        pub const BACKGROUND_COLS_DARKNESS: &str = "background_cols_darkness";
        /// Horizontal Gaussian.
        pub const SMOOTH_ROWS: &str = "smooth_rows";
        /// Vertical Gaussian.
        pub const SMOOTH_COLS: &str = "smooth_cols";
    }

    /// `shaders/detect.wgsl`.
    pub mod detect {
        /// Per-pixel candidate flags.
        pub const MARK_CANDIDATES: &str = "mark_candidates";
        /// Candidates per row.
        pub const COUNT_ROW_CANDIDATES: &str = "count_row_candidates";
        /// Prefix sum of the row counts, detection counts.
        pub const SCAN_ROWS: &str = "scan_rows";
        /// The candidate list in raster order.
        pub const SCATTER_CANDIDATES: &str = "scatter_candidates";
        /// Centroid, area and acceptance per kept candidate.
        pub const MEASURE_DOTS: &str = "measure_dots";
    }

    /// `shaders/match_dots.wgsl`.
    pub mod match_dots {
        /// Nothing assigned; pass 1 predicts from `pred`.
        pub const RESET_MARKERS: &str = "reset_markers";
        /// No dot claimed.
        pub const RESET_DOTS: &str = "reset_dots";
        /// Mutual pass: each marker's nearest dot.
        pub const NEAREST_DOT_PER_MARKER: &str = "nearest_dot_per_marker";
        /// Mutual pass: each dot's nearest marker.
        pub const NEAREST_MARKER_PER_DOT: &str = "nearest_marker_per_dot";
        /// Mutual pass: keep the mutual choices.
        pub const RESOLVE_MUTUAL: &str = "resolve_mutual";
        /// Least-squares affine motion from the pass-1 pairs (one workgroup).
        pub const FIT_AFFINE: &str = "fit_affine";
        /// Pass-2 predictions through the affine model.
        pub const PREDICT_AFFINE: &str = "predict_affine";
        /// Step 2: the pass-1 pairs their lattice neighbours confirm.
        pub const NEIGHBOUR_SUPPORT: &str = "neighbour_support";
        /// Step 2: the unconfirmed pass-1 pairs released.
        pub const RELEASE_UNSUPPORTED: &str = "release_unsupported";
        /// Step 4: pairs off the affine model released.
        pub const RELEASE_OFF_MODEL: &str = "release_off_model";
        /// Pass 3 predicts from `pred` again.
        pub const RESTORE_PREDICTIONS: &str = "restore_predictions";
    }

    /// `shaders/field.wgsl`.
    pub mod field {
        /// Per-marker gradient, curl and divergence.
        pub const FIELD: &str = "field";
    }

    /// `shaders/poisson.wgsl` (the depth module's solver, feature `depth`).
    #[cfg(feature = "depth")]
    pub mod poisson {
        /// The right-hand side from the gradients.
        pub const DIVERGENCE: &str = "divergence";
        /// DCT-II along rows.
        pub const ROWS_FORWARD: &str = "rows_forward";
        /// DCT-II along columns and the division by the eigenvalues.
        pub const COLS_FORWARD_SOLVE: &str = "cols_forward_solve";
        /// Inverse DCT along columns.
        pub const COLS_INVERSE: &str = "cols_inverse";
        /// Inverse DCT along rows: the height.
        pub const ROWS_INVERSE: &str = "rows_inverse";
    }

    /// `shaders/depth_lookup.wgsl` (the depth module's lookup and marker fill, feature `depth`).
    #[cfg(feature = "depth")]
    pub mod depth_lookup {
        /// Per pixel: marker test, key, change and the table's gradient.
        pub const KEY_GRADIENTS: &str = "key_gradients";
        /// The marker pixels grown by one pixel.
        pub const DILATE_MARKERS: &str = "dilate_markers";
        /// Marker pixels filled from the known ones around them.
        pub const FILL_MARKERS: &str = "fill_markers";
    }

    /// `shaders/reduce.wgsl`.
    pub mod reduce {
        /// Frame counts and means (one workgroup).
        pub const REDUCE: &str = "reduce";
    }

    /// `shaders/contact.wgsl`.
    pub mod contact {
        /// Per-cell shading change against the reference, dots left out.
        pub const MEASURE_CELLS: &str = "measure_cells";
        /// Per-cell window vote: the mask.
        pub const VOTE_CELLS: &str = "vote_cells";
        /// The packed mask and its moment sums (one workgroup).
        pub const REDUCE_CONTACT: &str = "reduce_contact";
    }
}

/// `shaders/preprocess.wgsl`.
pub const PREPROCESS: ShaderStage = {
    use entry::preprocess::*;
    ShaderStage {
        name: "preprocess",
        source: include_str!("../../shaders/preprocess.wgsl"),
        entry_points: &[
            DOWNSCALE_INTENSITY,
            BACKGROUND_ROWS,
            BACKGROUND_COLS_DARKNESS,
            SMOOTH_ROWS,
            SMOOTH_COLS,
        ],
        bindings: &[
            uniform(0, "params"),
            uniform(1, "scales"),
            read(2, "rgb_words"),
            read(3, "weights"),
            read_write(4, "intensity_sum"),
            read_write(5, "row_sum"),
            read_write(6, "darkness"),
            read_write(7, "row_smooth"),
            read_write(8, "smoothed"),
        ],
    }
};

/// `shaders/detect.wgsl`.
pub const DETECT: ShaderStage = {
    use entry::detect::*;
    ShaderStage {
        name: "detect",
        source: include_str!("../../shaders/detect.wgsl"),
        entry_points: &[
            MARK_CANDIDATES,
            COUNT_ROW_CANDIDATES,
            SCAN_ROWS,
            SCATTER_CANDIDATES,
            MEASURE_DOTS,
        ],
        bindings: &[
            uniform(0, "params"),
            read(1, "smoothed"),
            read(2, "darkness"),
            read_write(3, "flags"),
            read_write(4, "row_count"),
            read_write(5, "row_offset"),
            read_write(6, "candidates"),
            read_write(7, "counts"),
            read_write(8, "dots"),
        ],
    }
};

/// `shaders/match_dots.wgsl`.
pub const MATCH_DOTS: ShaderStage = {
    use entry::match_dots::*;
    ShaderStage {
        name: "match_dots",
        source: include_str!("../../shaders/match_dots.wgsl"),
        entry_points: &[
            RESET_MARKERS,
            RESET_DOTS,
            NEAREST_DOT_PER_MARKER,
            NEAREST_MARKER_PER_DOT,
            RESOLVE_MUTUAL,
            FIT_AFFINE,
            PREDICT_AFFINE,
            NEIGHBOUR_SUPPORT,
            RELEASE_UNSUPPORTED,
            RELEASE_OFF_MODEL,
            RESTORE_PREDICTIONS,
        ],
        bindings: &[
            uniform(0, "params"),
            read(1, "counts"),
            read(2, "dots"),
            read(3, "pred"),
            read_write(4, "pred2"),
            read_write(5, "marker_best"),
            read_write(6, "dot_best"),
            read_write(7, "assign"),
            read_write(8, "dot_claimed"),
            read_write(9, "affine"),
            read(10, "neighbors"),
        ],
    }
};

/// `shaders/field.wgsl`.
pub const FIELD: ShaderStage = ShaderStage {
    name: "field",
    source: include_str!("../../shaders/field.wgsl"),
    entry_points: &[entry::field::FIELD],
    bindings: &[
        uniform(0, "params"),
        read(1, "reference"),
        read(2, "neighbors"),
        read(3, "dots"),
        read(4, "assign"),
        read(5, "pred2"),
        read_write(6, "markers"),
    ],
};

/// `shaders/reduce.wgsl`.
pub const REDUCE: ShaderStage = ShaderStage {
    name: "reduce",
    source: include_str!("../../shaders/reduce.wgsl"),
    entry_points: &[entry::reduce::REDUCE],
    bindings: &[
        uniform(0, "params"),
        read(1, "reference"),
        read(2, "markers"),
        read(3, "counts"),
        read(4, "dots"),
        read_write(5, "sums"),
    ],
};

/// `shaders/poisson.wgsl`: the depth module's Poisson solve (not a tracker stage, so not in
/// [`ALL`]; it binds fewer storage buffers than the largest stage).
#[cfg(feature = "depth")]
pub const POISSON: ShaderStage = {
    use entry::poisson::*;
    ShaderStage {
        name: "poisson",
        source: include_str!("../../shaders/poisson.wgsl"),
        entry_points: &[
            DIVERGENCE,
            ROWS_FORWARD,
            COLS_FORWARD_SOLVE,
            COLS_INVERSE,
            ROWS_INVERSE,
        ],
        bindings: &[
            uniform(0, "pp"),
            read(1, "grad"),
            read(2, "basis"),
            read_write(3, "work_a"),
            read_write(4, "work_b"),
            read_write(5, "height"),
        ],
    }
};

/// `shaders/depth_lookup.wgsl`: the depth module's colour change to gradient lookup and marker
/// fill (not a tracker stage, so not in [`ALL`]; it binds fewer storage buffers than the
/// largest stage).
#[cfg(feature = "depth")]
pub const DEPTH_LOOKUP: ShaderStage = {
    use entry::depth_lookup::*;
    ShaderStage {
        name: "depth_lookup",
        source: include_str!("../../shaders/depth_lookup.wgsl"),
        entry_points: &[KEY_GRADIENTS, DILATE_MARKERS, FILL_MARKERS],
        bindings: &[
            uniform(0, "dl"),
            read(1, "frame_words"),
            read(2, "pixel_planes"),
            read(3, "corners"),
            read_write(4, "grad"),
            read_write(5, "change"),
            read_write(6, "dark"),
            read_write(7, "known"),
            read_write(8, "counts"),
        ],
    }
};

/// `shaders/contact.wgsl`.
pub const CONTACT: ShaderStage = {
    use entry::contact::*;
    ShaderStage {
        name: "contact",
        source: include_str!("../../shaders/contact.wgsl"),
        entry_points: &[MEASURE_CELLS, VOTE_CELLS, REDUCE_CONTACT],
        bindings: &[
            uniform(0, "params"),
            uniform(1, "contact"),
            read(2, "rgb_words"),
            read(3, "reference_words"),
            read(4, "reference_dots"),
            read(5, "smoothed"),
            read_write(6, "cell_state"),
            read_write(7, "cell_shading"),
            read_write(8, "cell_in"),
            read_write(9, "mask"),
            read_write(10, "sums"),
        ],
    }
};

/// Every stage, in pipeline order.
pub const ALL: [ShaderStage; 6] = [PREPROCESS, DETECT, MATCH_DOTS, FIELD, REDUCE, CONTACT];

/// The most storage buffers any stage binds: the per-stage limit a device must offer.
pub const MAX_STORAGE_BUFFERS_PER_STAGE: u32 = {
    let mut max = 0;
    let mut k = 0;
    while k < ALL.len() {
        let n = ALL[k].storage_buffers();
        if n > max {
            max = n;
        }
        k += 1;
    }
    max
};

#[cfg(test)]
mod tests;
