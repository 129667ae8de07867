//! Frame files: truncated JPEGs and PNGs are errors naming the file, and an image's size is read
//! from its header and bounded before any pixel is decoded.

use std::path::{Path, PathBuf};

use tacflow_test_support as common;

use tacflow_io::{image_dimensions, load_rgb, load_rgb_expecting, IoError, MAX_DECODE_BYTES};

fn temp_dir(name: &str) -> common::TempDir {
    common::TempDir::new("tacflow-frame-files", name)
}

/// Writes `src` cut to `fraction` of its length into `dir`, named after the cut.
fn cut(src: &Path, fraction: f64, dir: &Path) -> PathBuf {
    let bytes = std::fs::read(src).unwrap();
    let n = ((bytes.len() as f64) * fraction) as usize;
    assert!(n < bytes.len(), "the cut keeps the whole file");
    let ext = src.extension().unwrap().to_str().unwrap();
    let out = dir.join(format!("cut_{:03}.{ext}", (fraction * 100.0).round()));
    std::fs::write(&out, &bytes[..n]).unwrap();
    out
}

#[test]
fn truncated_jpegs_and_pngs_are_errors_naming_the_file() {
    let dir = temp_dir("truncated");
    let sources = [common::gelslim_ref(), common::gsmini(0)];
    for src in &sources {
        // The whole file loads.
        load_rgb(src).unwrap_or_else(|e| panic!("{}: {e}", src.display()));
        for fraction in [0.10, 0.50, 0.99] {
            let path = cut(src, fraction, &dir);
            let e = load_rgb(&path).expect_err(&format!(
                "{} cut at {fraction} decoded without an error",
                src.display()
            ));
            let text = e.to_string();
            assert!(
                text.contains(path.file_name().unwrap().to_str().unwrap()),
                "the error does not name the file: {text}"
            );
            assert!(
                matches!(e, IoError::TruncatedImage { .. }),
                "{} cut at {fraction}: {e:?}",
                src.display()
            );
            // The size-checking loader refuses it as well.
            assert!(load_rgb_expecting(&path, 320, 240).is_err());
        }
    }
    // Only the last two bytes (the JPEG end-of-image marker) missing.
    let bytes = std::fs::read(common::gelslim_ref()).unwrap();
    let path = dir.join("no_eoi.jpg");
    std::fs::write(&path, &bytes[..bytes.len() - 2]).unwrap();
    let e = load_rgb(&path).unwrap_err();
    assert!(matches!(e, IoError::TruncatedImage { .. }), "{e:?}");
}

#[test]
fn every_cut_of_a_real_jpeg_is_refused() {
    // Every cut point from the first scan to the end: a JPEG decoder may fill the missing part
    // with grey and succeed, so the check must not depend on where the file ends.
    let bytes = std::fs::read(common::gelslim_ref()).unwrap();
    let step = (bytes.len() / 200).max(1);
    for n in (0..bytes.len()).step_by(step) {
        assert!(
            tacflow_io::image_file::jpeg_complete(&bytes[..n]).is_err(),
            "cut at {n} of {} bytes accepted",
            bytes.len()
        );
    }
    tacflow_io::image_file::jpeg_complete(&bytes).unwrap();
}

/// A 13000 x 13000 RGB PNG (507 MB of pixels, a few hundred kB on disk), written row by row.
fn huge_png(path: &Path) {
    let side = 13_000u32;
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(file, side, side);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut w = enc.write_header().unwrap();
    let mut stream = w.stream_writer().unwrap();
    let row = vec![128u8; side as usize * 3];
    for _ in 0..side {
        std::io::Write::write_all(&mut stream, &row).unwrap();
    }
    stream.finish().unwrap();
}

#[test]
fn a_huge_png_is_refused_from_its_header() {
    let dir = temp_dir("huge");
    let path = dir.join("huge.png");
    huge_png(&path);
    assert_eq!(image_dimensions(&path).unwrap(), (13_000, 13_000));
    // Against a reference size: refused from the header, naming the file and both sizes.
    let e = load_rgb_expecting(&path, 320, 240).unwrap_err();
    assert!(
        matches!(
            e,
            IoError::ImageSize {
                got_width: 13_000,
                got_height: 13_000,
                want_width: 320,
                want_height: 240,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("huge.png"), "{e}");
    // Without one: its pixels need more than the decoder may allocate, so the limit refuses it
    // before decoding (the image crate's own default, 512 MiB, would let it through).
    const _: () = assert!(13_000u64 * 13_000 * 3 > MAX_DECODE_BYTES);
    let e = match load_rgb(&path) {
        Ok(img) => panic!("decoded a {}x{} image", img.width(), img.height()),
        Err(e) => e,
    };
    match &e {
        IoError::Image { source, .. } => assert!(
            matches!(source, image::ImageError::Limits(_)),
            "not a limit error: {source:?}"
        ),
        other => panic!("not a decode error: {other:?}"),
    }
    assert!(e.to_string().contains("huge.png"), "{e}");
}

#[test]
fn a_frame_of_the_right_size_loads_and_a_wrong_size_is_refused() {
    let path = common::gsmini(5);
    let img = load_rgb_expecting(&path, 320, 240).unwrap();
    assert_eq!(img, load_rgb(&path).unwrap());
    let e = load_rgb_expecting(&path, 640, 480).unwrap_err();
    assert!(matches!(e, IoError::ImageSize { .. }), "{e:?}");
    assert!(e.to_string().contains("frame_0005.png"), "{e}");
}

#[test]
fn corrupt_and_missing_files_are_errors_naming_the_file() {
    let dir = common::TempDir::new("tacflow-bad-input", "files");
    let corrupt = dir.join("corrupt.png");
    let bytes = std::fs::read(common::gsmini(0)).unwrap();
    std::fs::write(&corrupt, &bytes[..bytes.len() / 3]).unwrap();
    let e = load_rgb(&corrupt).unwrap_err();
    assert!(e.to_string().contains("corrupt.png"), "{e}");
    let garbage = dir.join("garbage.jpg");
    std::fs::write(&garbage, b"this is not an image").unwrap();
    let e = load_rgb(&garbage).unwrap_err();
    assert!(e.to_string().contains("garbage.jpg"), "{e}");
    let e = load_rgb(&dir.join("absent.png")).unwrap_err();
    assert!(e.to_string().contains("absent.png"), "{e}");
}
