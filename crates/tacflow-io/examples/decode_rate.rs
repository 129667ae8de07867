//! Decoding speed of an MJPEG AVI's frames, the decoders side by side in one run on the same
//! frames (so the comparison holds on a busy machine): tacflow-io's `JpegDecoder` and
//!
//! - at full size, the image crate's own loading path (zune-jpeg);
//! - at a DCT scale, `jpeg-decoder`'s scaled decode (which tacflow-io used for every scale
//!   before its 1/8 DC decoder), and at 1/8 also zune-jpeg's full-size decode box-averaged by 8
//!   (zune-jpeg has no DCT scaling).
//!
//! usage: `cargo run --release -p tacflow-io --example decode_rate -- FILE.avi [PASSES] [SCALE]`
//!
//! Prints, per decoder, the best pass's time per frame (ms) over PASSES passes (default 5);
//! SCALE is 1, 1/2, 1/4 or 1/8 (default 1). "PIXELS DIFFER" marks a decoder whose pixels are not
//! tacflow-io's (by a checksum of every frame).

use std::time::Instant;

use tacflow_io::avi::AviReader;
use tacflow_io::{DctScale, JpegDecoder};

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
    let n = jpegs.len().max(1) as f64;
    let best = |f: &mut dyn FnMut(&[u8]) -> u64| {
        let mut best = f64::INFINITY;
        let mut check = 0u64;
        for _ in 0..passes.max(1) {
            let t = Instant::now();
            for j in &jpegs {
                check = check.wrapping_add(f(j));
            }
            best = best.min(t.elapsed().as_secs_f64() * 1e3 / n);
        }
        (best, check)
    };
    let checksum = |px: &[u8]| {
        px.iter()
            .fold(0u64, |h, &b| h.wrapping_mul(31).wrapping_add(u64::from(b)))
    };
    let mut dec = JpegDecoder::new(scale);
    let (ms, a) = best(&mut |j| checksum(dec.decode(j).expect("decodes").as_raw()));
    println!(
        "tacflow-io JpegDecoder at 1/{}: {ms:.3} ms/frame ({:.0} frames/s), {} frames",
        scale.divisor(),
        1e3 / ms,
        jpegs.len()
    );
    if scale == DctScale::Full {
        let (ms, b) = best(&mut |j| {
            let img = image::load_from_memory_with_format(j, image::ImageFormat::Jpeg)
                .expect("decodes")
                .to_rgb8();
            checksum(img.as_raw())
        });
        println!(
            "image::load_from_memory + to_rgb8: {ms:.3} ms/frame ({:.0} frames/s){}",
            1e3 / ms,
            if a == b { "" } else { " PIXELS DIFFER" }
        );
        return Ok(());
    }
    let (ms, b) = best(&mut |j| {
        let mut d = jpeg_decoder::Decoder::new(j);
        d.read_info().expect("a header");
        let info = d.info().expect("a header");
        let (w, h) = scale.apply(u32::from(info.width), u32::from(info.height));
        d.scale(w as u16, h as u16).expect("scales");
        checksum(&d.decode().expect("decodes"))
    });
    println!(
        "jpeg-decoder at 1/{}: {ms:.3} ms/frame ({:.0} frames/s){}",
        scale.divisor(),
        1e3 / ms,
        if a == b { "" } else { " PIXELS DIFFER" }
    );
    if scale == DctScale::Eighth {
        let (ms, _) = best(&mut |j| {
            let img = image::load_from_memory_with_format(j, image::ImageFormat::Jpeg)
                .expect("decodes")
                .to_rgb8();
            let (w, h) = img.dimensions();
            let small =
                image::imageops::resize(&img, w / 8, h / 8, image::imageops::FilterType::Triangle);
            checksum(small.as_raw())
        });
        println!(
            "zune-jpeg (image) at full size, then resized to 1/8: {ms:.3} ms/frame ({:.0} frames/s; other pixels by design)",
            1e3 / ms
        );
    }
    Ok(())
}
