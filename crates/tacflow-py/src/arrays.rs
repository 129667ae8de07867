//! numpy arrays in and out: checks that give a `ValueError` (never a crash) for a wrong type,
//! dtype, shape or size, and the RGB8 bytes the core reads.

use numpy::ndarray::{ArrayView3, Axis};
use numpy::PyUntypedArrayMethods;
use numpy::{PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArray};
use pyo3::prelude::*;

use crate::errors::invalid;

/// An `(H, W, 3)` `uint8` array, checked, borrowed for reading.
pub fn image_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<PyReadonlyArray3<'py, u8>> {
    let untyped = obj.cast::<PyUntypedArray>().map_err(|_| {
        invalid(format!(
            "{what} must be a numpy array of shape (H, W, 3) and dtype uint8, got {}",
            type_name(obj)
        ))
    })?;
    // A masked array is an ndarray whose mask the pixels would silently drop.
    let masked = obj
        .py()
        .import("numpy.ma")
        .and_then(|ma| ma.getattr("MaskedArray"))
        .and_then(|cls| obj.is_instance(&cls))?;
    if masked {
        return Err(invalid(format!(
            "{what} is a masked array; its mask would be ignored: pass `a.filled(value)` or \
             `a.data`"
        )));
    }
    let shape = untyped.shape().to_vec();
    if shape.len() != 3 || shape[2] != 3 {
        return Err(invalid(format!(
            "{what} must have shape (H, W, 3) (RGB, or BGR with bgr=True), got {shape:?}"
        )));
    }
    let dtype = untyped.dtype();
    let arr = obj.cast::<PyArray3<u8>>().map_err(|_| {
        invalid(format!(
            "{what} must have dtype uint8, got {}",
            dtype
                .str()
                .map(|s| s.to_string())
                .unwrap_or_else(|_| "another dtype".into())
        ))
    })?;
    if shape[0] == 0 || shape[1] == 0 {
        return Err(invalid(format!("{what} is empty: shape {shape:?}")));
    }
    // The frame limits of every other input (image files, JPEG, raw stdin), checked before
    // anything is copied: a zero-stride view can claim 100000 x 100000 px in a few bytes.
    use tacflow_io::limits::{MAX_DECODE_BYTES, MAX_FRAME_SIDE};
    let side = MAX_FRAME_SIDE as usize;
    let bytes = (shape[0] as u128) * (shape[1] as u128) * 3;
    if shape[0] > side || shape[1] > side || bytes > u128::from(MAX_DECODE_BYTES) {
        return Err(invalid(format!(
            "{what} is too large: shape {shape:?} (at most {MAX_FRAME_SIDE} px a side and {} \
             MiB a frame)",
            MAX_DECODE_BYTES >> 20
        )));
    }
    arr.try_readonly()
        .map_err(|e| invalid(format!("{what} cannot be read: {e}")))
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".into())
}

/// Width and height of an `(H, W, 3)` view, px.
pub fn size(view: &ArrayView3<'_, u8>) -> (u32, u32) {
    let s = view.shape();
    // Checked to fit in `image_array`.
    (s[1] as u32, s[0] as u32)
}

/// Writes `view` into `buf` as row-major RGB8 (swapping the channels of BGR input). One pass;
/// `buf` keeps its allocation from frame to frame.
pub fn fill_rgb(view: &ArrayView3<'_, u8>, bgr: bool, buf: &mut Vec<u8>) {
    buf.clear();
    buf.reserve(view.len());
    for row in view.axis_iter(Axis(0)) {
        for px in row.axis_iter(Axis(0)) {
            if bgr {
                buf.extend_from_slice(&[px[2], px[1], px[0]]);
            } else {
                buf.extend_from_slice(&[px[0], px[1], px[2]]);
            }
        }
    }
}

/// An RGB image as an `(H, W, 3)` array, channels swapped to BGR when asked.
pub fn image_to_py<'py>(
    py: Python<'py>,
    img: image::RgbImage,
    bgr: bool,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let (w, h) = img.dimensions();
    let mut raw = img.into_raw();
    if bgr {
        for px in raw.chunks_exact_mut(3) {
            px.swap(0, 2);
        }
    }
    let arr = numpy::ndarray::Array3::from_shape_vec((h as usize, w as usize, 3), raw)
        .map_err(|e| invalid(format!("image buffer: {e}")))?;
    // `to_pyarray` would copy; moving the owned array hands its buffer to numpy.
    Ok(numpy::IntoPyArray::into_pyarray(arr, py))
}

/// An `(H, W, 3)` RGB8 copy of `obj` as an image (for drawing).
pub fn to_rgb_image(obj: &Bound<'_, PyAny>, what: &str, bgr: bool) -> PyResult<image::RgbImage> {
    let arr = image_array(obj, what)?;
    let view = arr.as_array();
    let (w, h) = size(&view);
    let mut buf = Vec::new();
    fill_rgb(&view, bgr, &mut buf);
    image::RgbImage::from_raw(w, h, buf).ok_or_else(|| invalid(format!("{what}: bad buffer")))
}

/// The bytes of a C-contiguous (row-major) array, read in place; `None` for any other layout.
/// numpy's `as_slice` also accepts Fortran order, whose bytes are not row-major pixels.
pub fn row_major<'a>(arr: &'a PyReadonlyArray3<'_, u8>) -> Option<&'a [u8]> {
    if arr.is_c_contiguous() {
        arr.as_slice().ok()
    } else {
        None
    }
}
