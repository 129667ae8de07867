//! Decoding speed of an MJPEG AVI's frames, the decoders side by side in one run on the same
//! frames: tacflow-io's `JpegDecoder` (at 1/8 its DC decoder `jpeg_dc`, at full size zune-jpeg)
//! and
//!
//! - `jpeg-decoder` at the scale (DCT-scaled below full size: what tacflow-io used for every
//!   scale before its 1/8 DC decoder);
//! - at full size, the image crate's own loading path (zune-jpeg, copied once more); at 1/8,
//!   zune-jpeg's full-size decode resized to 1/8 (zune-jpeg has no DCT scaling);
//! - with the feature `turbojpeg`, libjpeg-turbo (the `turbojpeg` crate, vendored build) at the
//!   same scale.
//!
//! usage: `cargo run --release -p tacflow-io --example decode_rate -- FILE.avi [PASSES] [SCALE]`
//! (`--features turbojpeg` before `--` adds libjpeg-turbo)
//!
//! Each pass decodes every frame once with each decoder in turn, so that a busy machine's slow
//! spells fall on all of them alike; printed per decoder: the best pass's and the median pass's
//! time per frame (ms) over PASSES passes (default 5). SCALE is 1, 1/2, 1/4 or 1/8 (default 1).
//! "other pixels" marks a decoder whose pixels are not tacflow-io's (by a checksum of every
//! frame).

use std::time::Instant;

use tacflow_io::avi::AviReader;
use tacflow_io::{DctScale, JpegDecoder};

/// A decoder under test: its name and one frame's decode, returning a checksum of its pixels.
type Candidate<'a> = (String, Box<dyn FnMut(&[u8]) -> u64 + 'a>);

/// A checksum of every byte of a frame's pixels.
fn checksum(px: &[u8]) -> u64 {
    px.iter()
        .fold(0u64, |h, &b| h.wrapping_mul(31).wrapping_add(u64::from(b)))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or("usage: decode_rate FILE.avi [PASSES] [SCALE]")?;
    let passes: usize = args.get(1).map_or(Ok(5), |s| s.parse())?;
    let scale = match args.get(2) {
        Some(s) => DctScale::parse(s).ok_or("SCALE: 1, 1/2, 1/4 or 1/8")?,
        None => DctScale::Full,
    };
    let mut avi = AviReader::open(std::path::Path::new(path))?;
    let mut jpegs = Vec::with_capacity(avi.frames.len());
    for i in 0..avi.frames.len() {
        let mut buf = Vec::new();
        avi.read_frame(i, &mut buf)?;
        jpegs.push(buf);
    }
    let d = scale.divisor();
    let mut candidates: Vec<Candidate> = Vec::new();
    let mut dec = JpegDecoder::new(scale);
    candidates.push((
        format!("tacflow-io JpegDecoder at 1/{d}"),
        Box::new(move |j| checksum(dec.decode(j).expect("decodes").as_raw())),
    ));
    candidates.push((
        format!("jpeg-decoder at 1/{d}"),
        Box::new(move |j| {
            let mut dec = jpeg_decoder::Decoder::new(j);
            dec.read_info().expect("a header");
            let info = dec.info().expect("a header");
            let (w, h) = scale.apply(u32::from(info.width), u32::from(info.height));
            dec.scale(w as u16, h as u16).expect("scales");
            checksum(&dec.decode().expect("decodes"))
        }),
    ));
    #[cfg(feature = "turbojpeg")]
    {
        let factor = turbojpeg::ScalingFactor::new(1, d as usize);
        let mut dec = turbojpeg::Decompressor::new()?;
        dec.set_scaling_factor(factor)?;
        let mut px = Vec::new();
        candidates.push((
            format!("libjpeg-turbo (turbojpeg) at 1/{d}"),
            Box::new(move |j| {
                let header = dec.read_header(j).expect("a header").scaled(factor);
                px.resize(header.width * header.height * 3, 0);
                let image = turbojpeg::Image {
                    pixels: px.as_mut_slice(),
                    width: header.width,
                    pitch: header.width * 3,
                    height: header.height,
                    format: turbojpeg::PixelFormat::RGB,
                };
                dec.decompress(j, image).expect("decodes");
                checksum(&px)
            }),
        ));
    }
    if scale == DctScale::Full {
        candidates.push((
            "image::load_from_memory + to_rgb8 (zune-jpeg)".into(),
            Box::new(|j| {
                let img = image::load_from_memory_with_format(j, image::ImageFormat::Jpeg)
                    .expect("decodes")
                    .to_rgb8();
                checksum(img.as_raw())
            }),
        ));
    }
    if scale == DctScale::Eighth {
        candidates.push((
            "zune-jpeg (image) at full size, then resized to 1/8".into(),
            Box::new(|j| {
                let img = image::load_from_memory_with_format(j, image::ImageFormat::Jpeg)
                    .expect("decodes")
                    .to_rgb8();
                let (w, h) = img.dimensions();
                let small = image::imageops::resize(
                    &img,
                    w / 8,
                    h / 8,
                    image::imageops::FilterType::Triangle,
                );
                checksum(small.as_raw())
            }),
        ));
    }
    let n = jpegs.len().max(1) as f64;
    let mut times = vec![Vec::new(); candidates.len()];
    let mut checks = vec![0u64; candidates.len()];
    for _ in 0..passes.max(1) {
        for ((_, decode), (t, check)) in candidates
            .iter_mut()
            .zip(times.iter_mut().zip(checks.iter_mut()))
        {
            let start = Instant::now();
            let mut sum = 0u64;
            for j in &jpegs {
                sum = sum.wrapping_add(decode(j));
            }
            t.push(start.elapsed().as_secs_f64() * 1e3 / n);
            *check = sum;
        }
    }
    println!(
        "{} frames of {path}, {} passes, decoders interleaved",
        jpegs.len(),
        passes.max(1)
    );
    for ((name, _), (t, check)) in candidates.iter().zip(times.iter_mut().zip(&checks)) {
        t.sort_by(f64::total_cmp);
        let (best, median) = (t[0], t[t.len() / 2]);
        println!(
            "{name}: best {best:.3} ms/frame ({:.0} frames/s), median {median:.3} ms{}",
            1e3 / best,
            if *check == checks[0] {
                ""
            } else {
                ", other pixels"
            }
        );
    }
    Ok(())
}
