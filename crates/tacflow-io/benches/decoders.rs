//! Criterion bench: the JPEG decoders side by side on the same frames, at the GelSight Mini
//! preset's 1/8 DCT scale and at full size.
//!
//! Frames: real GelSight Mini samples (`tacflow_test_support::gsmini`) scaled to the sensor's
//! 3280 x 2464 and to 320 x 240, JPEG-encoded once outside the timed loop (the image crate's
//! encoder: baseline, 4:4:4, as ffmpeg writes `big.avi` from the same PNGs; quality
//! [`QUALITY`]). Each iteration decodes the next frame of [`FRAMES`] in turn, so the Huffman
//! data is not one frame's. Decoders:
//!
//! - `jpeg_dc`: tacflow-io's [`JpegDecoder`] at 1/8 (DC coefficients only), what every face
//!   uses at 1/8;
//! - `jpeg_decoder`: the pure-Rust `jpeg-decoder`, DCT-scaled (the 1/8 path before `jpeg_dc`)
//!   and at full size;
//! - `zune_jpeg`: tacflow-io's [`JpegDecoder`] at full size (zune-jpeg, the image loader's
//!   decoder); zune-jpeg has no DCT scaling, so at 1/8 it is its full decode box-averaged by 8;
//! - `turbojpeg` (feature `turbojpeg`): libjpeg-turbo through the `turbojpeg` crate, DCT-scaled
//!   and at full size.
//!
//! `cargo bench -p tacflow-io --bench decoders` (add `--features turbojpeg` for libjpeg-turbo).
//! Criterion's elements/s are frames/s.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use image::RgbImage;
use tacflow_io::{DctScale, JpegDecoder};

/// Sample frames encoded (the press, the slide and the reference: Huffman data of each kind).
const FRAMES: [usize; 6] = [0, 40, 80, 120, 160, 200];

/// JPEG quality of the encoded frames: about ffmpeg's `-q:v 3`, which `big.avi` uses.
const QUALITY: u8 = 90;

/// The frames at `width` x `height`, JPEG-encoded.
fn jpegs(width: u32, height: u32) -> Vec<Vec<u8>> {
    FRAMES
        .iter()
        .map(|&i| {
            let frame = tacflow_io::load_rgb(&tacflow_test_support::gsmini(i))
                .expect("the GelSight Mini samples (../shared/samples)");
            let frame = if frame.dimensions() == (width, height) {
                frame
            } else {
                image::imageops::resize(
                    &frame,
                    width,
                    height,
                    image::imageops::FilterType::Triangle,
                )
            };
            let mut buf = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, QUALITY)
                .encode_image(&frame)
                .expect("encodes");
            buf
        })
        .collect()
}

/// `jpeg-decoder` at `scale` (RGB), as tacflow-io used it at every DCT scale before `jpeg_dc`.
fn jpeg_decoder_at(j: &[u8], scale: DctScale) -> Vec<u8> {
    let mut d = jpeg_decoder::Decoder::new(j);
    d.read_info().expect("a header");
    let info = d.info().expect("a header");
    let (w, h) = scale.apply(u32::from(info.width), u32::from(info.height));
    d.scale(w as u16, h as u16).expect("scales");
    d.decode().expect("decodes")
}

/// An 8x8 box average of a full-size frame: zune-jpeg's stand-in for a 1/8 decode (not the
/// same pixels as an IDCT at 1/8; only its cost is compared).
fn box_eighth(img: &RgbImage) -> RgbImage {
    let (w, h) = (img.width() / 8, img.height() / 8);
    RgbImage::from_fn(w, h, |x, y| {
        let mut sum = [0u32; 3];
        for dy in 0..8 {
            for dx in 0..8 {
                let p = img.get_pixel(8 * x + dx, 8 * y + dy);
                for (s, &c) in sum.iter_mut().zip(&p.0) {
                    *s += u32::from(c);
                }
            }
        }
        image::Rgb(sum.map(|s| ((s + 32) / 64) as u8))
    })
}

/// libjpeg-turbo at `scale`, into `out` (RGB).
#[cfg(feature = "turbojpeg")]
fn turbojpeg_at(d: &mut turbojpeg::Decompressor, j: &[u8], scale: DctScale, out: &mut Vec<u8>) {
    let factor = turbojpeg::ScalingFactor::new(1, scale.divisor() as usize);
    d.set_scaling_factor(factor).expect("a scale it has");
    let header = d.read_header(j).expect("a header").scaled(factor);
    out.resize(header.width * header.height * 3, 0);
    let image = turbojpeg::Image {
        pixels: out.as_mut_slice(),
        width: header.width,
        pitch: header.width * 3,
        height: header.height,
        format: turbojpeg::PixelFormat::RGB,
    };
    d.decompress(j, image).expect("decodes");
}

/// Runs `decode` on the frames in turn, one a iteration.
fn each_frame<'a>(
    g: &mut criterion::BenchmarkGroup<'a, criterion::measurement::WallTime>,
    name: &str,
    frames: &[Vec<u8>],
    mut decode: impl FnMut(&[u8]) -> usize,
) {
    let mut k = 0;
    g.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % frames.len();
            std::hint::black_box(decode(&frames[k]))
        })
    });
}

fn decoders(c: &mut Criterion) {
    for (w, h, sample_size) in [(3280, 2464, 20), (320, 240, 50)] {
        let frames = jpegs(w, h);
        let mut g = c.benchmark_group(format!("decode_{w}x{h}"));
        g.sample_size(sample_size);
        g.throughput(Throughput::Elements(1));
        // At the preset's 1/8.
        let mut dc = JpegDecoder::new(DctScale::Eighth);
        each_frame(&mut g, "eighth/jpeg_dc", &frames, |j| {
            dc.decode(j).expect("decodes").len()
        });
        each_frame(&mut g, "eighth/jpeg_decoder", &frames, |j| {
            jpeg_decoder_at(j, DctScale::Eighth).len()
        });
        let mut full = JpegDecoder::new(DctScale::Full);
        each_frame(&mut g, "eighth/zune_jpeg_box_averaged", &frames, |j| {
            box_eighth(&full.decode(j).expect("decodes")).len()
        });
        #[cfg(feature = "turbojpeg")]
        {
            let mut d = turbojpeg::Decompressor::new().expect("libjpeg-turbo");
            let mut out = Vec::new();
            each_frame(&mut g, "eighth/turbojpeg", &frames, |j| {
                turbojpeg_at(&mut d, j, DctScale::Eighth, &mut out);
                out.len()
            });
        }
        // At full size.
        each_frame(&mut g, "full/zune_jpeg", &frames, |j| {
            full.decode(j).expect("decodes").len()
        });
        each_frame(&mut g, "full/jpeg_decoder", &frames, |j| {
            jpeg_decoder_at(j, DctScale::Full).len()
        });
        #[cfg(feature = "turbojpeg")]
        {
            let mut d = turbojpeg::Decompressor::new().expect("libjpeg-turbo");
            let mut out = Vec::new();
            each_frame(&mut g, "full/turbojpeg", &frames, |j| {
                turbojpeg_at(&mut d, j, DctScale::Full, &mut out);
                out.len()
            });
        }
        g.finish();
    }
}

// criterion_group! makes an undocumented `pub fn benches`: the group of the decoder benchmarks.
#[allow(missing_docs)]
mod group {
    use super::*;
    criterion_group!(benches, decoders);
}
use group::benches;
criterion_main!(benches);
