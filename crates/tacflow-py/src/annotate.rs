//! `annotate` and `annotate_pair`: the drawing of `tacflow annotate` as numpy arrays.

use numpy::PyArray3;
use pyo3::prelude::*;
use tacflow_annotate::{AnnotateStyle, Annotator, SensorView};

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

/// The frame with displacement arrows (lengthened `arrow_scale` times; yellow matched, white
/// inferred, red missing, all outlined) and, in a band below the frame, its features and
/// `name`, as `tacflow annotate` draws it. Returns a new (H + band, W, 3) uint8 array in the
/// channel order of `frame` (`bgr=True` for OpenCV images); the frame's own rows are the top H.
#[pyfunction]
#[pyo3(signature = (frame, features, *, name = "", arrow_scale = 8.0, bgr = false))]
pub fn annotate<'py>(
    py: Python<'py>,
    frame: &Bound<'py, PyAny>,
    features: &PyTactileFrame,
    name: &str,
    arrow_scale: f32,
    bgr: bool,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let a = annotator(arrow_scale)?;
    let img = to_rgb_image(frame, "frame", bgr)?;
    check_size(&img, features, "frame")?;
    let drawn = py.detach(|| a.annotate(&img, &features.inner, name));
    image_to_py(py, drawn, bgr)
}

/// Two sensors side by side (as `tacflow annotate --left --right`): each image with its arrows,
/// and a band below with each sensor's features and name and a line with Diff and the combined
/// Curl of `pair`.
#[pyfunction]
#[pyo3(signature = (left, left_features, right, right_features, pair, *, mirror_right = true, arrow_scale = 8.0, left_name = "", right_name = "", bgr = false))]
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
    left_name: &str,
    right_name: &str,
    bgr: bool,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let a = annotator(arrow_scale)?;
    let l = to_rgb_image(left, "left", bgr)?;
    let r = to_rgb_image(right, "right", bgr)?;
    check_size(&l, left_features, "left")?;
    check_size(&r, right_features, "right")?;
    let drawn = py.detach(|| {
        a.annotate_pair(
            SensorView {
                image: &l,
                frame: &left_features.inner,
                name: left_name,
            },
            SensorView {
                image: &r,
                frame: &right_features.inner,
                name: right_name,
            },
            &pair.inner,
            mirror_right,
        )
    });
    image_to_py(py, drawn, bgr)
}
