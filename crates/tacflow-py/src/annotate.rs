//! `annotate` and `annotate_pair`: the drawing of `tacflow annotate` as numpy arrays.

use numpy::PyArray3;
use pyo3::prelude::*;
use tacflow_annotate::{AnnotateStyle, Annotator};

use crate::arrays::{image_to_py, to_rgb_image};
use crate::errors::{invalid, IntoPyResult};
use crate::tracker::{PyPairFeatures, PyTactileFrame};

fn annotator(arrow_scale: f32) -> PyResult<Annotator> {
    Annotator::new(AnnotateStyle {
        arrow_scale,
        ..AnnotateStyle::default()
    })
    .py_err()
}

fn check_size(img: &image::RgbImage, f: &PyTactileFrame, what: &str) -> PyResult<()> {
    // Marker positions are px of the tracked frame; a picture of another size would put the
    // arrows in the wrong place.
    let outside = f.inner.markers.iter().any(|m| {
        let [x, y] = m.reference_px;
        x >= img.width() as f32 || y >= img.height() as f32
    });
    if outside {
        return Err(invalid(format!(
            "{what} ({}x{} px) is smaller than the frame its features were tracked on",
            img.width(),
            img.height()
        )));
    }
    Ok(())
}

/// The frame with displacement arrows (lengthened `arrow_scale` times; yellow matched, cyan
/// inferred, red missing) and the feature panel, as `tacflow annotate` draws it. Returns a new
/// (H, W, 3) uint8 array in the channel order of `frame` (`bgr=True` for OpenCV images).
#[pyfunction]
#[pyo3(signature = (frame, features, *, arrow_scale = 8.0, bgr = false))]
pub fn annotate<'py>(
    py: Python<'py>,
    frame: &Bound<'py, PyAny>,
    features: &PyTactileFrame,
    arrow_scale: f32,
    bgr: bool,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let a = annotator(arrow_scale)?;
    let img = to_rgb_image(frame, "frame", bgr)?;
    check_size(&img, features, "frame")?;
    let drawn = py.detach(|| a.annotate(&img, &features.inner));
    image_to_py(py, drawn, bgr)
}

/// Two sensors side by side (as `tacflow annotate --left --right`): each image with its arrows
/// and panel, and a panel with Diff and the combined Curl of `pair`.
#[pyfunction]
#[pyo3(signature = (left, left_features, right, right_features, pair, *, mirror_right = true, arrow_scale = 8.0, bgr = false))]
#[allow(clippy::too_many_arguments)]
pub fn annotate_pair<'py>(
    py: Python<'py>,
    left: &Bound<'py, PyAny>,
    left_features: &PyTactileFrame,
    right: &Bound<'py, PyAny>,
    right_features: &PyTactileFrame,
    pair: &PyPairFeatures,
    mirror_right: bool,
    arrow_scale: f32,
    bgr: bool,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let a = annotator(arrow_scale)?;
    let l = to_rgb_image(left, "left", bgr)?;
    let r = to_rgb_image(right, "right", bgr)?;
    check_size(&l, left_features, "left")?;
    check_size(&r, right_features, "right")?;
    let drawn = py.detach(|| {
        a.annotate_pair(
            &l,
            &left_features.inner,
            &r,
            &right_features.inner,
            &pair.inner,
            mirror_right,
        )
    });
    image_to_py(py, drawn, bgr)
}
