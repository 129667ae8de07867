//! The reference (no-contact) frame of a sequence: a file decoded exactly as the frames are, or
//! the pixel-wise mean of the sequence's first frames.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use image::RgbImage;
use tacflow_io::source::{DecodeStage, RawFrame};
use tacflow_io::{DecodeOptions, Frame, Item};

use crate::error::{Result, RunError};
use crate::losses::Losses;

/// Where a sequence's reference comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ReferenceSpec {
    /// An image file, decoded as the frames are (DCT scale and crop), so it has their size.
    File(PathBuf),
    /// The pixel-wise mean of the sequence's first N frames (at least 1), which are frames of
    /// the sequence too.
    FirstFrames(u32),
}

impl Default for ReferenceSpec {
    /// The first frame.
    fn default() -> Self {
        ReferenceSpec::FirstFrames(1)
    }
}

impl ReferenceSpec {
    /// Reads a reference file now (decoded with `decode`, as the frames are), once for every
    /// sequence of a run; the first frames are read later, per sequence, by [`acquire`].
    pub fn resolve(&self, decode: DecodeOptions) -> Result<ReferenceSource> {
        Ok(match self {
            ReferenceSpec::File(path) => ReferenceSource::Image {
                image: load_reference_file(path, decode)?,
                name: path.display().to_string(),
            },
            ReferenceSpec::FirstFrames(n) => ReferenceSource::FirstFrames((*n).max(1)),
        })
    }
}

/// A [`ReferenceSpec`] with its file read.
#[derive(Clone, Debug)]
pub enum ReferenceSource {
    /// A reference image, decoded as the frames are.
    Image {
        /// The pixels.
        image: RgbImage,
        /// The file, for messages.
        name: String,
    },
    /// The mean of the first N frames of each sequence (N >= 1).
    FirstFrames(u32),
}

/// A sequence's reference once acquired.
#[derive(Debug)]
pub struct Reference {
    /// The pixels.
    pub image: RgbImage,
    /// What it is, for messages: the file, or "the first N frame(s) of SOURCE".
    pub name: String,
    /// The frames read to make it, still to be processed (in order).
    pub frames: VecDeque<Frame>,
}

/// Reads a reference image file decoded as the frames are (DCT scale and crop), so that it
/// has their size.
pub fn load_reference_file(path: &Path, decode: DecodeOptions) -> Result<RgbImage> {
    let mut stage = DecodeStage::new(decode);
    let payload = tacflow_io::readers::read_image_file(path)?;
    match stage.decode(Item::Frame(RawFrame {
        sequence: 0,
        timestamp_s: 0.0,
        name: path.display().to_string(),
        payload,
    })) {
        Item::Frame(f) => Ok(f.image),
        Item::Skipped { reason, .. } => Err(RunError::Reference(reason)),
        Item::Gap { .. } => Err(RunError::Reference(format!(
            "{}: a file has no gaps",
            path.display()
        ))),
    }
}

/// Pixel-wise mean of frames of one size, rounded to the nearest level.
pub fn mean_image(frames: &[&RgbImage]) -> RgbImage {
    let Some(first) = frames.first() else {
        return RgbImage::new(0, 0);
    };
    let (w, h) = first.dimensions();
    let mut sum = vec![0u32; first.as_raw().len()];
    for f in frames {
        for (s, p) in sum.iter_mut().zip(f.as_raw()) {
            *s += u32::from(*p);
        }
    }
    let n = frames.len() as u32;
    let px = sum.iter().map(|s| ((s + n / 2) / n) as u8).collect();
    RgbImage::from_raw(w, h, px).unwrap_or_else(|| RgbImage::new(0, 0))
}

/// The reference of a sequence: the image of `reference` when it has one, else the mean of
/// the first N frames of `source`, which are kept in [`Reference::frames`]. Skipped frames
/// and gaps on the way are counted in `losses` and handed to `on_loss`.
pub fn acquire(
    reference: &ReferenceSource,
    source: &mut dyn Iterator<Item = tacflow_io::Result<Item>>,
    description: &str,
    losses: &mut Losses,
    on_loss: &mut dyn FnMut(&Item) -> Result<()>,
) -> Result<Reference> {
    let needed = match reference {
        ReferenceSource::Image { image, name } => {
            return Ok(Reference {
                image: image.clone(),
                name: name.clone(),
                frames: VecDeque::new(),
            })
        }
        ReferenceSource::FirstFrames(n) => (*n).max(1) as usize,
    };
    let mut frames = VecDeque::with_capacity(needed);
    while frames.len() < needed {
        match losses.next_frame(source, on_loss)? {
            Some(f) => frames.push_back(f),
            None => {
                return Err(RunError::TooFewReferenceFrames {
                    description: description.to_string(),
                    got: frames.len(),
                    needed,
                })
            }
        }
    }
    let imgs: Vec<&RgbImage> = frames.iter().map(|f| &f.image).collect();
    Ok(Reference {
        image: mean_image(&imgs),
        name: format!("the first {} frame(s) of {description}", frames.len()),
        frames,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_rounds_to_the_nearest_level() {
        let a = RgbImage::from_pixel(2, 1, image::Rgb([10, 0, 255]));
        let b = RgbImage::from_pixel(2, 1, image::Rgb([11, 1, 254]));
        let m = mean_image(&[&a, &b]);
        assert_eq!(m.get_pixel(1, 0).0, [11, 1, 255]);
        assert_eq!(mean_image(&[]).dimensions(), (0, 0));
    }
}
