//! # tacflow-py
//!
//! The `tacflow` Python package: [`tacflow`]'s marker tracker, pair features, drawing and
//! placing controller for numpy, OpenCV and robot code. Built by maturin into one abi3 wheel
//! (CPython >= 3.9); the Python side (`python/tacflow`) re-exports this extension module,
//! `tacflow._tacflow`, and adds the frame sources' `open()` and the exception classes.
//!
//! Conventions are the core's: image axes x right, y down, px; tactile features in the sensor
//! frame x right, z up; curl and divergence dimensionless. Frames are `(H, W, 3)` `uint8` numpy
//! arrays, RGB unless a tracker was made with `bgr=True` (OpenCV). A C-contiguous RGB frame is
//! read in place (no copy); the GIL is released while a frame is processed, so trackers in
//! several Python threads run in parallel.
//!
//! This crate is tested from Python (`crates/tacflow-py/tests`, pytest against the installed
//! wheel): a Rust test binary would embed the interpreter, and the extension module leaves
//! linking libpython to the interpreter that imports it.

mod annotate;
mod arrays;
mod control;
mod depth;
mod errors;
mod json;
mod source;
mod tracker;

use pyo3::prelude::*;

/// The extension module `tacflow._tacflow`; the `tacflow` package re-exports its contents.
#[pymodule]
fn _tacflow(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MATCHED", tracker::STATE_MATCHED)?;
    m.add("INFERRED", tracker::STATE_INFERRED)?;
    m.add("MISSING", tracker::STATE_MISSING)?;
    // The camera presets `tacflow.open` knows, by name (tacflow-io's list).
    let presets: Vec<&str> = tacflow_io::presets().iter().map(|p| p.name).collect();
    m.add("PRESETS", pyo3::types::PyTuple::new(m.py(), presets)?)?;
    m.add_class::<tracker::PyMarkerTracker>()?;
    m.add_class::<tracker::PyTactileFrame>()?;
    m.add_class::<tracker::PyPairFeatures>()?;
    m.add_function(wrap_pyfunction!(tracker::pair_features, m)?)?;
    m.add_function(wrap_pyfunction!(annotate::annotate, m)?)?;
    m.add_function(wrap_pyfunction!(annotate::annotate_pair, m)?)?;
    m.add_class::<control::PyPlacingController>()?;
    m.add_class::<control::PyCommand>()?;
    m.add_class::<depth::PyDepthCalibration>()?;
    m.add_class::<depth::PyDepthEstimator>()?;
    m.add_function(wrap_pyfunction!(depth::calibrate_depth, m)?)?;
    m.add_class::<source::PyFrameSource>()?;
    m.add_function(wrap_pyfunction!(source::open_source, m)?)?;
    m.add_function(wrap_pyfunction!(source::is_camera_name, m)?)?;
    m.add_function(wrap_pyfunction!(source::monotonic_s, m)?)?;
    Ok(())
}
