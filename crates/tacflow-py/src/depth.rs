//! Shape from shading for Python: `calibrate_depth`, `DepthCalibration`, `DepthEstimator`
//! (numpy in and out, the GIL released while a frame is processed).

use std::sync::{Arc, Mutex};

use numpy::ndarray::{Array2, Array3};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use tacflow::{DepthCalibration, DepthCalibrationConfig, DepthError, DepthEstimator, DepthMap};

use crate::arrays::to_rgb_image;
use crate::errors::{chain, invalid, kind_of, new_err, Kind};

/// A depth error as a Python exception (whole source chain in the message).
fn depth_err(e: DepthError) -> PyErr {
    let kind = match &e {
        DepthError::Io(_) => Kind::Source,
        DepthError::File { source, .. } if matches!(**source, DepthError::Io(_)) => Kind::Source,
        DepthError::Backend(core) => kind_of(core),
        _ => Kind::InvalidInput,
    };
    new_err(kind, chain(&e))
}

/// A depth calibration (the lookup table from colour change to surface gradient of one
/// sensor). Made by `calibrate_depth`, `DepthCalibration.load(path)` or
/// `DepthCalibration.from_bytes(data)`.
#[pyclass(module = "tacflow", name = "DepthCalibration", frozen)]
pub struct PyDepthCalibration {
    inner: Arc<DepthCalibration>,
}

#[pymethods]
impl PyDepthCalibration {
    /// Reads a `.tfdepth` file (refuses other format versions and damaged files).
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let cal = py
            .detach(|| DepthCalibration::load(&path))
            .map_err(depth_err)?;
        Ok(Self {
            inner: Arc::new(cal),
        })
    }

    /// A calibration from the bytes of a `.tfdepth` file.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        let cal = DepthCalibration::from_bytes(data).map_err(depth_err)?;
        Ok(Self {
            inner: Arc::new(cal),
        })
    }

    /// Writes the calibration to `path` (replacing a file there).
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        py.detach(|| self.inner.save(&path)).map_err(depth_err)
    }

    /// The `.tfdepth` file's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_bytes())
    }

    /// Width of the frames it is for, px.
    #[getter]
    fn width(&self) -> u32 {
        self.inner.frame_size().0
    }

    /// Height of the frames it is for, px.
    #[getter]
    fn height(&self) -> u32 {
        self.inner.frame_size().1
    }

    /// Size of one pixel on the gel, mm per px.
    #[getter]
    fn mm_per_px(&self) -> f64 {
        self.inner.mm_per_px()
    }

    /// Diameter of the calibration ball, mm.
    #[getter]
    fn ball_diameter_mm(&self) -> f64 {
        self.inner.ball_diameter_mm()
    }

    /// The fitted presses: dicts of `center_px` (x, y), `contact_radius_px`, `depth_mm`.
    #[getter]
    fn presses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for p in self.inner.presses() {
            let d = PyDict::new(py);
            d.set_item("center_px", (p.center_px[0], p.center_px[1]))?;
            d.set_item("contact_radius_px", p.contact_radius_px)?;
            d.set_item("depth_mm", p.depth_mm)?;
            list.append(d)?;
        }
        Ok(list)
    }
}

/// Calibrates depth from a reference frame (nothing touching the gel) and presses of a ball of
/// `ball_diameter_mm` (mm) on a sensor of `mm_per_px`. Frames are (H, W, 3) uint8 arrays, RGB
/// (or BGR with `bgr=True`). Returns `(calibration, reports)`: one report dict per press,
/// `{"index", "fitted", "center_px", "contact_radius_px", "depth_mm"}` or `{"index", "fitted":
/// False, "refused": reason}`.
#[pyfunction]
#[pyo3(signature = (reference, presses, ball_diameter_mm, mm_per_px, lut_bins = tacflow::DEFAULT_LUT_BINS, bgr = false))]
pub fn calibrate_depth<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    presses: Vec<Bound<'py, PyAny>>,
    ball_diameter_mm: f64,
    mm_per_px: f64,
    lut_bins: u32,
    bgr: bool,
) -> PyResult<(PyDepthCalibration, Bound<'py, PyList>)> {
    let reference = to_rgb_image(reference, "reference", bgr)?;
    let presses = presses
        .iter()
        .enumerate()
        .map(|(k, p)| to_rgb_image(p, &format!("presses[{k}]"), bgr))
        .collect::<PyResult<Vec<_>>>()?;
    let config = DepthCalibrationConfig {
        ball_diameter_mm,
        mm_per_px,
        lut_bins,
    };
    let (cal, reports) = py
        .detach(|| DepthCalibration::from_presses(&reference, &presses, &config))
        .map_err(depth_err)?;
    let list = PyList::empty(py);
    for r in &reports {
        let d = PyDict::new(py);
        d.set_item("index", r.index)?;
        match &r.outcome {
            Ok(p) => {
                d.set_item("fitted", true)?;
                d.set_item("center_px", (p.center_px[0], p.center_px[1]))?;
                d.set_item("contact_radius_px", p.contact_radius_px)?;
                d.set_item("depth_mm", p.depth_mm)?;
            }
            Err(e) => {
                d.set_item("fitted", false)?;
                d.set_item("refused", e.to_string())?;
            }
        }
        list.append(d)?;
    }
    Ok((
        PyDepthCalibration {
            inner: Arc::new(cal),
        },
        list,
    ))
}

/// Height maps of frames of a calibrated sensor. `backend`: "cpu", "gpu" or "auto" (the
/// per-frame lookup, fill and solve). `process(frame)` returns a dict: `height_mm` (H, W)
/// float32 (mm, positive into the gel), `normals` (H, W, 3) float32 (unit, camera frame: x
/// right, y down, z into the gel, pointing toward the camera), `contact` (H, W) bool, and the
/// floats `max_height_mm`, `noise_mm`, the int `contact_px` and the str `backend`. The GIL is
/// released while a frame is processed.
#[pyclass(module = "tacflow", name = "DepthEstimator", frozen)]
pub struct PyDepthEstimator {
    state: Mutex<(DepthEstimator, Option<DepthMap>)>,
    bgr: bool,
    backend_notice: Option<String>,
}

#[pymethods]
impl PyDepthEstimator {
    #[new]
    #[pyo3(signature = (calibration, backend = "cpu", bgr = false))]
    fn new(
        py: Python<'_>,
        calibration: &PyDepthCalibration,
        backend: &str,
        bgr: bool,
    ) -> PyResult<Self> {
        let choice = match backend.to_ascii_lowercase().as_str() {
            "cpu" => tacflow::BackendChoice::Cpu,
            "gpu" => tacflow::BackendChoice::Gpu,
            "auto" => tacflow::BackendChoice::Auto,
            _ => {
                return Err(invalid(format!(
                    "backend must be \"cpu\", \"gpu\" or \"auto\", got {backend:?}"
                )))
            }
        };
        let cal = calibration.inner.clone();
        let est = py
            .detach(|| DepthEstimator::new(cal, choice))
            .map_err(depth_err)?;
        Ok(Self {
            backend_notice: est.backend_notice().map(str::to_owned),
            state: Mutex::new((est, None)),
            bgr,
        })
    }

    /// The height map of `frame` ((H, W, 3) uint8 of the calibration's size); see the class.
    fn process<'py>(
        &self,
        py: Python<'py>,
        frame: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let img = to_rgb_image(frame, "frame", self.bgr)?;
        let map = py
            .detach(|| {
                let mut guard = self.state.lock().unwrap_or_else(|p| p.into_inner());
                let (est, last) = &mut *guard;
                match last.take() {
                    Some(mut m) => est.process_into(&img, &mut m).map(|()| m),
                    None => est.process(&img),
                }
            })
            .map_err(depth_err)?;
        let (w, h) = (map.width as usize, map.height as usize);
        let d = PyDict::new(py);
        let shape_err = |e: numpy::ndarray::ShapeError| invalid(format!("depth map: {e}"));
        d.set_item(
            "height_mm",
            Array2::from_shape_vec((h, w), map.height_mm.clone())
                .map_err(shape_err)?
                .into_pyarray(py),
        )?;
        let normals: Vec<f32> = map.normals.iter().flatten().copied().collect();
        d.set_item(
            "normals",
            Array3::from_shape_vec((h, w, 3), normals)
                .map_err(shape_err)?
                .into_pyarray(py),
        )?;
        d.set_item(
            "contact",
            Array2::from_shape_vec((h, w), map.contact.clone())
                .map_err(shape_err)?
                .into_pyarray(py),
        )?;
        d.set_item("max_height_mm", map.max_height_mm)?;
        d.set_item("noise_mm", map.noise_mm)?;
        d.set_item("contact_px", map.contact_px)?;
        d.set_item(
            "backend",
            match map.backend {
                tacflow::DepthBackendKind::Cpu => "cpu",
                tacflow::DepthBackendKind::Gpu => "gpu",
            },
        )?;
        let mut guard = self.state.lock().unwrap_or_else(|p| p.into_inner());
        guard.1 = Some(map);
        Ok(d)
    }

    /// Why "auto" fell back to the CPU, or None.
    #[getter]
    fn backend_notice(&self) -> Option<String> {
        self.backend_notice.clone()
    }
}
