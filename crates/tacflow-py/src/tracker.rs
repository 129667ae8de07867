//! `MarkerTracker`, `TactileFrame`, `PairFeatures` and `pair_features`.

use std::sync::Mutex;

use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyMapping};
use tacflow::{
    BackendChoice, FeatureRecord, FrameInfo, MarkerState, MarkerTracker, SourceRecord,
    TactileFrame, TrackerConfig,
};

use crate::arrays::{fill_rgb, image_array, row_major, size};
use crate::errors::{invalid, new_err, IntoPyResult, Kind};

/// `TactileFrame.state` code of a marker matched to a dot of its frame.
pub const STATE_MATCHED: u8 = 0;
/// `TactileFrame.state` code of a marker placed by its matched neighbours' motion.
pub const STATE_INFERRED: u8 = 1;
/// `TactileFrame.state` code of a marker neither matched nor inferred.
pub const STATE_MISSING: u8 = 2;

fn state_code(s: MarkerState) -> u8 {
    match s {
        MarkerState::Matched => STATE_MATCHED,
        MarkerState::Inferred => STATE_INFERRED,
        MarkerState::Missing => STATE_MISSING,
    }
}

/// What a tracker keeps between frames: the core tracker and the buffer that strided or BGR
/// frames are converted into (kept, so that conversion allocates once).
struct TrackerState {
    tracker: MarkerTracker,
    scratch: Vec<u8>,
}

/// Tracks the markers of one tactile sensor against its reference (no-contact) frame.
///
/// `reference`: an (H, W, 3) uint8 array, RGB (or BGR with `bgr=True`, as OpenCV gives), a
/// contiguous array or a strided view. `backend`: "cpu", "gpu" (WGSL compute shaders through
/// wgpu) or "auto" (the GPU when one opens, else the CPU; see `backend_notice`). `track`:
/// follow each frame from the previous one (a sequence); False matches every frame against the
/// reference alone. Frames given to `process` must have the reference's size and channel order.
///
/// Thread safety: `process` releases the GIL, so trackers in different threads run in parallel;
/// calls on one tracker from several threads take turns. Do not write into a frame array from
/// another thread while `process` reads it.
#[pyclass(module = "tacflow", name = "MarkerTracker", frozen)]
pub struct PyMarkerTracker {
    state: Mutex<TrackerState>,
    bgr: bool,
    width: u32,
    height: u32,
    marker_count: usize,
    dot_diameter_px: f32,
    spacing_px: f32,
    downscale: u32,
    backend: &'static str,
    backend_notice: Option<String>,
    adapter: Option<String>,
    reference_px: Vec<[f32; 2]>,
}

fn backend_choice(name: &str) -> PyResult<BackendChoice> {
    match name.to_ascii_lowercase().as_str() {
        "cpu" => Ok(BackendChoice::Cpu),
        "gpu" => Ok(BackendChoice::Gpu),
        "auto" => Ok(BackendChoice::Auto),
        _ => Err(invalid(format!(
            "backend must be \"cpu\", \"gpu\" or \"auto\", got {name:?}"
        ))),
    }
}

/// Source fields a frame may carry (from `tacflow.open`'s meta dict).
#[derive(Clone, Debug, Default)]
struct FrameMeta {
    /// The frame's name from its source.
    name: Option<String>,
    /// The source's fields given (a partial dict leaves the rest `None`).
    source: SourceRecord,
}

/// The `meta` dict of a frame from a source ("name", "sequence", "timestamp_s",
/// "dropped_before"), from its [`FrameInfo`]; [`read_meta`] reads it back.
pub fn meta_dict<'py>(py: Python<'py>, info: &FrameInfo) -> PyResult<Bound<'py, PyDict>> {
    let meta = PyDict::new(py);
    meta.set_item("name", &info.name)?;
    meta.set_item("sequence", info.sequence)?;
    meta.set_item("timestamp_s", info.timestamp_s)?;
    meta.set_item("dropped_before", info.dropped_before)?;
    Ok(meta)
}

fn read_meta(meta: Option<&Bound<'_, PyAny>>) -> PyResult<FrameMeta> {
    let Some(meta) = meta.filter(|m| !m.is_none()) else {
        return Ok(FrameMeta::default());
    };
    let map = meta.cast::<PyMapping>().map_err(|_| {
        invalid("meta must be a mapping (the dict a tacflow.open source yields) or None")
    })?;
    fn get<'py, T>(map: &Bound<'py, PyMapping>, key: &str) -> PyResult<Option<T>>
    where
        T: for<'a> FromPyObject<'a, 'py>,
        for<'a> <T as FromPyObject<'a, 'py>>::Error: Into<PyErr>,
    {
        if !map.contains(key)? {
            return Ok(None);
        }
        let v = map.get_item(key)?;
        if v.is_none() {
            return Ok(None);
        }
        v.extract::<T>()
            .map(Some)
            .map_err(|e| invalid(format!("meta[{key:?}]: {}", Into::<PyErr>::into(e))))
    }
    let m = FrameMeta {
        name: get(map, "name")?,
        source: SourceRecord {
            timestamp_s: get(map, "timestamp_s")?,
            sequence: get(map, "sequence")?,
            dropped_before: get(map, "dropped_before")?,
            latency_ms: None,
        },
    };
    if m.source.timestamp_s.is_some_and(|t| !t.is_finite()) {
        return Err(invalid(
            "meta[\"timestamp_s\"] must be a finite number of seconds",
        ));
    }
    Ok(m)
}

#[pymethods]
impl PyMarkerTracker {
    #[new]
    #[pyo3(signature = (reference, backend = "cpu", track = true, bgr = false))]
    fn new(
        py: Python<'_>,
        reference: &Bound<'_, PyAny>,
        backend: &str,
        track: bool,
        bgr: bool,
    ) -> PyResult<Self> {
        let choice = backend_choice(backend)?;
        let arr = image_array(reference, "reference")?;
        let view = arr.as_array();
        let (w, h) = size(&view);
        let config = TrackerConfig {
            backend: choice,
            track_sequence: track,
            ..TrackerConfig::default()
        };
        let contiguous = if bgr { None } else { row_major(&arr) };
        let tracker = py
            .detach(|| {
                let mut buf = Vec::new();
                let rgb = match contiguous {
                    Some(s) => s,
                    None => {
                        fill_rgb(&view, bgr, &mut buf);
                        &buf
                    }
                };
                MarkerTracker::new(w, h, rgb, &config)
            })
            .py_err()?;
        let cal = tracker.calibration();
        let reference_px = cal
            .reference()
            .iter()
            .map(|r| [cal.to_input(r[0]), cal.to_input(r[1])])
            .collect();
        Ok(Self {
            width: w,
            height: h,
            marker_count: tracker.marker_count(),
            dot_diameter_px: cal.dot_diameter_px(),
            spacing_px: cal.spacing_px(),
            downscale: cal.downscale(),
            backend: tracker.backend().as_str(),
            backend_notice: tracker.backend_notice().map(str::to_owned),
            adapter: tracker.adapter_name().map(str::to_owned),
            reference_px,
            bgr,
            state: Mutex::new(TrackerState {
                tracker,
                scratch: Vec::new(),
            }),
        })
    }

    /// Processes one frame (same size and channel order as the reference) and returns its
    /// TactileFrame. `meta`: the dict a `tacflow.open` source yields with the frame (its
    /// `timestamp_s`, `name`, `sequence` and `dropped_before` are kept on the result), or None.
    /// The GIL is released while the frame is processed.
    #[pyo3(signature = (frame, meta = None))]
    fn process(
        &self,
        py: Python<'_>,
        frame: &Bound<'_, PyAny>,
        meta: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyTactileFrame> {
        let meta = read_meta(meta)?;
        let arr = image_array(frame, "frame")?;
        let view = arr.as_array();
        let (w, h) = size(&view);
        // A C-contiguous RGB frame is read where numpy keeps it; anything else is converted
        // into the tracker's scratch buffer (with the GIL released too).
        let contiguous = if self.bgr { None } else { row_major(&arr) };
        let bgr = self.bgr;
        let mut out = TactileFrame::default();
        py.detach(|| {
            let mut guard = self.state.lock().unwrap_or_else(|p| p.into_inner());
            let st = &mut *guard;
            match contiguous {
                Some(rgb) => st.tracker.process_into(w, h, rgb, &mut out),
                None => {
                    fill_rgb(&view, bgr, &mut st.scratch);
                    st.tracker.process_into(w, h, &st.scratch, &mut out)
                }
            }
        })
        .py_err()?;
        Ok(PyTactileFrame { inner: out, meta })
    }

    /// Forgets the sequence: the next frame is matched against the reference alone and gets
    /// index 0.
    fn reset(&self) {
        let mut st = self.state.lock().unwrap_or_else(|p| p.into_inner());
        st.tracker.reset_tracking();
    }

    /// Width of the frames this tracker takes, px.
    #[getter]
    fn width(&self) -> u32 {
        self.width
    }
    /// Height of the frames this tracker takes, px.
    #[getter]
    fn height(&self) -> u32 {
        self.height
    }
    /// Whether frames are BGR (OpenCV) instead of RGB.
    #[getter]
    fn bgr(&self) -> bool {
        self.bgr
    }
    /// Number of reference markers found by calibration.
    #[getter]
    fn marker_count(&self) -> usize {
        self.marker_count
    }
    /// Marker dot diameter found by calibration, input px.
    #[getter]
    fn dot_diameter_px(&self) -> f32 {
        self.dot_diameter_px
    }
    /// Nearest-neighbour distance of the marker lattice, input px.
    #[getter]
    fn spacing_px(&self) -> f32 {
        self.spacing_px
    }
    /// Factor by which frames are downscaled before the stages run (1 = full size).
    #[getter]
    fn downscale(&self) -> u32 {
        self.downscale
    }
    /// The backend that runs the frames: "cpu" or "gpu".
    #[getter]
    fn backend(&self) -> &'static str {
        self.backend
    }
    /// Why backend="auto" runs on the CPU (the GPU's error), or None.
    #[getter]
    fn backend_notice(&self) -> Option<String> {
        self.backend_notice.clone()
    }
    /// Name of the GPU adapter (GPU backend only), or None.
    #[getter]
    fn adapter(&self) -> Option<String> {
        self.adapter.clone()
    }
    /// Reference marker positions, (N, 2) float64, input px, image axes (x right, y down).
    #[getter]
    fn reference_px<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points(py, self.reference_px.iter().copied())
    }

    fn __repr__(&self) -> String {
        format!(
            "MarkerTracker({}x{} px, {} markers, dot {:.1} px, spacing {:.1} px, backend={:?})",
            self.width,
            self.height,
            self.marker_count,
            self.dot_diameter_px,
            self.spacing_px,
            self.backend
        )
    }
}

/// (N, 2) float64 array of points.
fn points<'py>(
    py: Python<'py>,
    it: impl ExactSizeIterator<Item = [f32; 2]>,
) -> Bound<'py, PyArray2<f64>> {
    let n = it.len();
    let flat: Vec<f64> = it.flat_map(|p| [p[0] as f64, p[1] as f64]).collect();
    Array2::from_shape_vec((n, 2), flat)
        .expect("two values per point")
        .into_pyarray(py)
}

fn per_marker<'py>(py: Python<'py>, it: impl Iterator<Item = f64>) -> Bound<'py, PyArray1<f64>> {
    Array1::from_iter(it).into_pyarray(py)
}

/// The tactile features of one frame. Units: displacements in px of the input frame, sensor
/// frame (x right, z up: an image shift down is a negative dz); positions in px, image axes
/// (x right, y down); curl and divergence dimensionless. A frame with `flags` set still carries
/// what could be computed; a controller should act only on frames whose `flags` is empty.
#[pyclass(module = "tacflow", name = "TactileFrame", frozen)]
pub struct PyTactileFrame {
    pub(crate) inner: TactileFrame,
    meta: FrameMeta,
}

#[pymethods]
impl PyTactileFrame {
    /// 0-based index of the frame since the tracker was made or reset.
    #[getter]
    fn index(&self) -> u64 {
        self.inner.index
    }
    /// Mean curl over markers with a valid field (the paper's Curl), or None when no marker had
    /// one (flag "no_field").
    #[getter]
    fn curl(&self) -> Option<f32> {
        self.inner.curl
    }
    /// Mean divergence over markers with a valid field, or None.
    #[getter]
    fn divergence(&self) -> Option<f32> {
        self.inner.divergence
    }
    /// Mean displacement of matched markers, shape (2,) float64 [dx, dz], px, sensor frame; None
    /// when no marker was matched (flag "no_markers").
    #[getter]
    fn mean_displacement_px<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .mean_displacement_px
            .map(|d| per_marker(py, d.iter().map(|&v| v as f64)))
    }
    /// Markers matched to a dot of this frame.
    #[getter]
    fn matched(&self) -> usize {
        self.inner.matched
    }
    /// Markers not detected but placed by their matched neighbours' motion.
    #[getter]
    fn inferred(&self) -> usize {
        self.inner.inferred
    }
    /// Markers neither matched nor inferred.
    #[getter]
    fn missing(&self) -> usize {
        self.inner.missing
    }
    /// Markers found in the reference frame.
    #[getter]
    fn markers_reference(&self) -> usize {
        self.inner.markers_reference
    }
    /// Dots accepted by detection in this frame.
    #[getter]
    fn markers_detected(&self) -> usize {
        self.inner.markers_detected
    }
    /// Markers with a valid local curl and divergence.
    #[getter]
    fn field_markers(&self) -> usize {
        self.inner.field_markers
    }
    /// Names of what is wrong with this frame: "no_markers", "low_match", "no_field",
    /// "dot_overflow", "tracking_lost", "foreign_pattern", "shading_changed", "faint_dots",
    /// "mirrored", "image_damaged".
    /// Empty when the frame can be acted on.
    #[getter]
    fn flags(&self) -> Vec<&'static str> {
        self.inner.flags.names()
    }
    /// True when no flag is set.
    #[getter]
    fn is_clear(&self) -> bool {
        self.inner.flags.is_clear()
    }
    /// Capture time of the frame, s on the source's monotonic clock, when it came from a source
    /// (`process(frame, meta)`); else None.
    #[getter]
    fn timestamp_s(&self) -> Option<f64> {
        self.meta.source.timestamp_s
    }
    /// The frame's name from its source (file path), or None.
    #[getter]
    fn name(&self) -> Option<String> {
        self.meta.name.clone()
    }
    /// "cpu" or "gpu".
    #[getter]
    fn backend(&self) -> Option<&'static str> {
        self.inner.backend.map(|b| b.as_str())
    }
    /// Wall time of the whole frame in the tracker, ms.
    #[getter]
    fn elapsed_ms(&self) -> f64 {
        self.inner.timings.total_ms
    }
    /// Reference positions of the markers, (N, 2) float64, px, image axes.
    #[getter]
    fn reference_px<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points(py, self.inner.markers.iter().map(|m| m.reference_px))
    }
    /// Positions in this frame, (N, 2) float64, px, image axes (a prediction for missing ones).
    #[getter]
    fn position_px<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points(py, self.inner.markers.iter().map(|m| m.position_px))
    }
    /// Displacements [dx, dz], (N, 2) float64, px, sensor frame (x right, z up).
    #[getter]
    fn displacement_px<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points(py, self.inner.markers.iter().map(|m| m.displacement_px))
    }
    /// Match state per marker, (N,) uint8: tacflow.MATCHED (0), INFERRED (1), MISSING (2).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        Array1::from_iter(self.inner.markers.iter().map(|m| state_code(m.state))).into_pyarray(py)
    }
    /// Per marker: its dot touches the image border in the reference, (N,) bool.
    #[getter]
    fn edge<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        Array1::from_iter(self.inner.markers.iter().map(|m| m.edge)).into_pyarray(py)
    }
    /// Local curl per marker, (N,) float64, NaN where the marker has no valid field.
    #[getter]
    fn marker_curl<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        per_marker(
            py,
            self.inner
                .markers
                .iter()
                .map(|m| m.curl.map_or(f64::NAN, f64::from)),
        )
    }
    /// Local divergence per marker, (N,) float64, NaN where the marker has no valid field.
    #[getter]
    fn marker_divergence<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        per_marker(
            py,
            self.inner
                .markers
                .iter()
                .map(|m| m.divergence.map_or(f64::NAN, f64::from)),
        )
    }

    /// Something touches the gel: the contact mask covers a lattice cell (spacing^2) and the
    /// frame has none of the flags that make a contact untrustworthy; in a sequence it stays
    /// set until the mask falls below half a lattice cell (hysteresis).
    #[getter]
    fn in_contact(&self) -> bool {
        self.inner.contact.in_contact
    }
    /// Area of the contact mask, px^2 (also when not `in_contact`: a smaller or flagged mask).
    #[getter]
    fn contact_area_px2(&self) -> f32 {
        self.inner.contact.area_px2
    }
    /// Centroid of the contact mask, (2,) float64 [x, y], px, image axes; None without a mask.
    #[getter]
    fn contact_centroid_px<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .contact
            .centroid_px
            .map(|c| per_marker(py, c.iter().map(|&v| v as f64)))
    }
    /// Semi-axes [major, minor] of the mask's ellipse, (2,) float64, px; None without a mask.
    #[getter]
    fn contact_axes_px<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .contact
            .axes_px
            .map(|c| per_marker(py, c.iter().map(|&v| v as f64)))
    }
    /// Direction of the ellipse's major axis, rad, sensor frame (counter-clockwise from +x as
    /// displayed), in (-pi/2, pi/2]; None for a round mask or none.
    #[getter]
    fn contact_orientation_rad(&self) -> Option<f32> {
        self.inner.contact.orientation_rad
    }
    /// Mean shading change inside the mask (RMS over R, G, B of the difference to the
    /// reference), intensity levels (0-255): a proxy of the indentation; None without a mask.
    #[getter]
    fn contact_shading(&self) -> Option<f32> {
        self.inner.contact.shading
    }
    /// Matched markers whose position lies in the contact mask.
    #[getter]
    fn contact_markers(&self) -> usize {
        self.inner.contact.contact_markers
    }
    /// Fraction of the contact's markers within 0.1 lattice spacings of the stick motion (the
    /// affine motion grown from the largest group of them moving together); None under 4.
    #[getter]
    fn stick_ratio(&self) -> Option<f32> {
        self.inner.contact.stick_ratio
    }
    /// RMS residual of the contact's markers from the stick motion, lattice spacings.
    #[getter]
    fn slip_score(&self) -> Option<f32> {
        self.inner.contact.slip_score
    }
    /// Rotation of the stick motion, rad, sensor frame (counter-clockwise positive).
    #[getter]
    fn stick_rotation_rad(&self) -> Option<f32> {
        self.inner.contact.stick_rotation_rad
    }
    /// Displacement of the stick motion at the contact's centroid, (2,) float64 [dx, dz], px,
    /// sensor frame.
    #[getter]
    fn stick_translation_px<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .contact
            .stick_translation_px
            .map(|c| per_marker(py, c.iter().map(|&v| v as f64)))
    }
    /// How far the contact's footprint slid against the gel since the contact began, px
    /// (sequences only; None for lone frames and frames without a stick motion).
    #[getter]
    fn slip_px(&self) -> Option<f32> {
        self.inner.contact.slip_px
    }
    /// `stick_ratio` under 0.7: part of the contact slips.
    #[getter]
    fn partial_slip(&self) -> bool {
        self.inner.contact.partial_slip
    }
    /// `slip_px` of half a lattice spacing or more: the object slides over the gel.
    #[getter]
    fn gross_slip(&self) -> bool {
        self.inner.contact.gross_slip
    }
    /// Mean curl of the contact's markers with a valid field (dimensionless), or None.
    #[getter]
    fn contact_curl(&self) -> Option<f32> {
        self.inner.contact.curl
    }
    /// Mean divergence of the contact's markers with a valid field (dimensionless), or None.
    #[getter]
    fn contact_divergence(&self) -> Option<f32> {
        self.inner.contact.divergence
    }
    /// The contact mask, (rows, columns) bool, one entry per cell of `contact_cell_px` x
    /// `contact_cell_px` input px (cell (r, c) covers rows r * cell .. (r + 1) * cell).
    #[getter]
    fn contact_mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        let m = &self.inner.contact.mask;
        let (nx, ny) = (m.cells_x as usize, m.cells_y as usize);
        let cells: Vec<bool> = (0..ny * nx)
            .map(|k| m.get((k % nx) as u32, (k / nx) as u32))
            .collect();
        Array2::from_shape_vec((ny, nx), cells)
            .expect("one entry per cell")
            .into_pyarray(py)
    }
    /// Edge of one contact mask cell, input px.
    #[getter]
    fn contact_cell_px(&self) -> u32 {
        self.inner.contact.mask.cell_px
    }

    /// The frame as one line of `tacflow features --markers` (with `markers=False`, as without
    /// `--markers`): the same keys and values. "frame" is `frame` if given, else the name from
    /// the source, else None. Frames from a source also carry "timestamp_s", "sequence" and
    /// "dropped_before".
    #[pyo3(signature = (frame = None, markers = true))]
    fn to_dict<'py>(
        &self,
        py: Python<'py>,
        frame: Option<String>,
        markers: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let name = frame.or_else(|| self.meta.name.clone());
        let record = FeatureRecord {
            source: self.meta.source.clone(),
            ..FeatureRecord::new(name.clone().unwrap_or_default(), &self.inner, markers)
        };
        let mut v = serde_json::to_value(&record)
            .map_err(|e| new_err(Kind::Runtime, format!("features record: {e}")))?;
        if name.is_none() {
            v["frame"] = serde_json::Value::Null;
        }
        let obj = crate::json::to_py(py, &v)?;
        Ok(obj.cast_into::<PyDict>()?)
    }

    fn __len__(&self) -> usize {
        self.inner.markers.len()
    }

    fn __repr__(&self) -> String {
        let opt = |v: Option<f32>| v.map_or("None".to_string(), |v| format!("{v:+.5}"));
        format!(
            "TactileFrame(index={}, curl={}, divergence={}, matched={}/{}, flags={:?})",
            self.inner.index,
            opt(self.inner.curl),
            opt(self.inner.divergence),
            self.inner.matched,
            self.inner.markers_reference,
            self.inner.flags.names()
        )
    }
}

/// Two sensors' features of the same instant, in sensor 1's tactile frame.
#[pyclass(module = "tacflow", name = "PairFeatures", frozen)]
#[derive(Clone)]
pub struct PyPairFeatures {
    pub(crate) inner: tacflow::PairFeatures,
    /// Both frames had no flags set.
    pub(crate) frames_clear: bool,
    /// Either frame reported gross slip.
    pub(crate) gross_slip: bool,
}

#[pymethods]
impl PyPairFeatures {
    /// Diff = mean z-displacement of sensor 1 minus that of sensor 2, px (paper eq. 4), or None
    /// when either has no matched marker.
    #[getter]
    fn diff_px(&self) -> Option<f32> {
        self.inner.diff_px
    }
    /// Mean of the two curls (sensor 2's mirrored when asked), dimensionless, or None.
    #[getter]
    fn curl(&self) -> Option<f32> {
        self.inner.curl
    }
    /// Sensor 1's curl, or None.
    #[getter]
    fn curl_first(&self) -> Option<f32> {
        self.inner.curl_first
    }
    /// Sensor 2's curl in sensor 1's frame, or None.
    #[getter]
    fn curl_second(&self) -> Option<f32> {
        self.inner.curl_second
    }
    /// Both frames were clear (no flags): the controller acts only on such samples.
    #[getter]
    fn frames_clear(&self) -> bool {
        self.frames_clear
    }
    /// Either frame reported gross slip (its contact slid against the gel): a controller made
    /// with `stop_on_gross_slip=True` stops on such a sample.
    #[getter]
    fn gross_slip(&self) -> bool {
        self.gross_slip
    }
    /// The features as a dict (JSON field names).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let v = serde_json::to_value(self.inner)
            .map_err(|e| new_err(Kind::Runtime, format!("pair record: {e}")))?;
        Ok(crate::json::to_py(py, &v)?.cast_into::<PyDict>()?)
    }
    fn __repr__(&self) -> String {
        format!(
            "PairFeatures(diff_px={:?}, curl={:?})",
            self.inner.diff_px, self.inner.curl
        )
    }
}

/// Diff and combined Curl of two frames taken at the same time (sensor 1 `first`, sensor 2
/// `second`). `mirror_second`: sensor 2 faces sensor 1 (a parallel gripper), so its x axis and
/// the sign of its curl are flipped into sensor 1's frame; Diff is unaffected.
#[pyfunction]
#[pyo3(signature = (first, second, mirror_second = true))]
pub fn pair_features(
    first: &PyTactileFrame,
    second: &PyTactileFrame,
    mirror_second: bool,
) -> PyPairFeatures {
    PyPairFeatures {
        inner: tacflow::pair_features(&first.inner, &second.inner, mirror_second),
        frames_clear: first.inner.flags.is_clear() && second.inner.flags.is_clear(),
        gross_slip: first.inner.contact.gross_slip || second.inner.contact.gross_slip,
    }
}
