//! `tacflow depth`: height maps of frames from a depth calibration (`tacflow calibrate-depth`),
//! as 16-bit PNG (1 level = 1 um) and `.npy` (float32 mm), plus one JSON line per frame.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use tacflow::{DepthCalibration, DepthEstimator, DepthMap};

use crate::args::BackendArg;
use crate::output::Printer;

/// Which files are written per frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum DepthFormat {
    /// `NAME_height.png` and `NAME_height.npy`.
    #[default]
    Both,
    /// `NAME_height.png`: 16-bit grey, 1 level = 1 um of height (0 to 65.535 mm).
    Png,
    /// `NAME_height.npy`: float32 mm, shape (height, width).
    Npy,
}

#[derive(Debug, Args)]
pub struct DepthArgs {
    /// The depth calibration (`tacflow calibrate-depth`).
    #[arg(long, short)]
    calibration: PathBuf,
    /// Output folder (created if missing).
    #[arg(long, short)]
    out: PathBuf,
    /// Files per frame.
    #[arg(long, value_enum, default_value_t)]
    format: DepthFormat,
    /// Also write `NAME_normals.npy` (float32, shape (height, width, 3): unit normals in the
    /// camera frame, x right, y down, z into the gel, pointing toward the camera) and
    /// `NAME_contact.png` (8-bit, 255 in contact).
    #[arg(long)]
    normals: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
    /// Where the Poisson solve runs.
    #[arg(long, value_enum, default_value_t)]
    backend: BackendArg,
    /// Frames: image files, folders or `*` patterns.
    #[arg(required = true)]
    frames: Vec<PathBuf>,
}

/// Units per mm of the 16-bit PNG: 1 level = 1 um.
const PNG_LEVELS_PER_MM: f32 = 1000.0;

fn outputs(a: &DepthArgs, frame: &Path) -> Vec<PathBuf> {
    let stem = frame
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "frame".into());
    let mut v = Vec::new();
    if a.format != DepthFormat::Npy {
        v.push(a.out.join(format!("{stem}_height.png")));
    }
    if a.format != DepthFormat::Png {
        v.push(a.out.join(format!("{stem}_height.npy")));
    }
    if a.normals {
        v.push(a.out.join(format!("{stem}_normals.npy")));
        v.push(a.out.join(format!("{stem}_contact.png")));
    }
    v
}

pub fn run(a: DepthArgs) -> Result<ExitCode> {
    let cal = DepthCalibration::load(&a.calibration)?;
    let frames = tacflow_io::files::expand_image_args(&a.frames, None)?;
    // Everything is checked before anything is written: a refused run leaves nothing behind.
    if a.out.exists() && !a.out.is_dir() {
        bail!("--out {} exists and is not a folder", a.out.display());
    }
    let mut all = Vec::new();
    for f in &frames {
        for p in outputs(&a, f) {
            if all.contains(&p) {
                bail!(
                    "two frames would write {} (frames of one name from different folders)",
                    p.display()
                );
            }
            if p.exists() && !a.force {
                bail!("{} exists; use --force to overwrite it", p.display());
            }
            all.push(p);
        }
    }
    if a.backend != BackendArg::Cpu {
        crate::backend::prepare_gpu_environment();
    }
    let mut est = DepthEstimator::new(Arc::new(cal), a.backend.choice())?;
    if let Some(n) = est.backend_notice() {
        eprintln!("tacflow: {n}");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let (w, h) = est.calibration().frame_size();
    let mut out = Printer::new();
    let mut map: Option<DepthMap> = None;
    for f in &frames {
        let frame = tacflow_io::load_rgb(f)?;
        let t = std::time::Instant::now();
        let m = match &mut map {
            Some(m) => {
                est.process_into(&frame, m)
                    .with_context(|| format!("depth of {}", f.display()))?;
                m
            }
            None => map.insert(
                est.process(&frame)
                    .with_context(|| format!("depth of {}", f.display()))?,
            ),
        };
        let ms = t.elapsed().as_secs_f64() * 1e3;
        for p in outputs(&a, f) {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.ends_with("_height.png") {
                write_height_png(&p, m, w, h)?;
            } else if name.ends_with("_height.npy") {
                write_atomic(&p, &npy_f32(&[h as usize, w as usize], &m.height_mm))?;
            } else if name.ends_with("_normals.npy") {
                let flat: Vec<f32> = m.normals.iter().flatten().copied().collect();
                write_atomic(&p, &npy_f32(&[h as usize, w as usize, 3], &flat))?;
            } else {
                let img = image::GrayImage::from_raw(
                    w,
                    h,
                    m.contact.iter().map(|&c| if c { 255 } else { 0 }).collect(),
                )
                .context("contact image")?;
                write_png(&p, |b| img.write_to(b, image::ImageFormat::Png))?;
            }
        }
        let line = serde_json::json!({
            "frame": f.display().to_string(),
            "max_height_mm": m.max_height_mm,
            "contact_px": m.contact_px,
            "noise_mm": m.noise_mm,
            "backend": format!("{:?}", m.backend).to_lowercase(),
            "elapsed_ms": ms,
        });
        out.write(format_args!("{line}\n"))?;
    }
    out.finish()?;
    Ok(ExitCode::SUCCESS)
}

/// The height map as 16-bit grey PNG, 1 level per um, negative heights at 0.
fn write_height_png(path: &Path, m: &DepthMap, w: u32, h: u32) -> Result<()> {
    let levels: Vec<u16> = m
        .height_mm
        .iter()
        .map(|&v| (v * PNG_LEVELS_PER_MM).round().clamp(0.0, u16::MAX as f32) as u16)
        .collect();
    let img: image::ImageBuffer<image::Luma<u16>, Vec<u16>> =
        image::ImageBuffer::from_raw(w, h, levels).context("height image")?;
    write_png(path, |b| img.write_to(b, image::ImageFormat::Png))
}

fn write_png(
    path: &Path,
    f: impl FnOnce(&mut std::io::Cursor<Vec<u8>>) -> image::ImageResult<()>,
) -> Result<()> {
    let mut buf = std::io::Cursor::new(Vec::new());
    f(&mut buf).with_context(|| format!("encoding {}", path.display()))?;
    write_atomic(path, buf.get_ref())
}

/// Writes `bytes` to a temporary file beside `path`, then renames it over `path`: an
/// interrupted run never leaves a truncated output.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = PathBuf::from(tmp);
    let result = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("writing {}", path.display()));
    }
    Ok(())
}

/// A `.npy` file (format 1.0) of little-endian float32 values of `shape`, C order.
fn npy_f32(shape: &[usize], values: &[f32]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + length (2) + header + newline: a multiple of 64 bytes.
    let total = (10 + header.len() + 1).next_multiple_of(64);
    header.push_str(&" ".repeat(total - 10 - header.len() - 1));
    header.push('\n');
    let mut out = Vec::with_capacity(total + 4 * values.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::npy_f32;

    #[test]
    fn npy_headers_are_padded_to_64_bytes() {
        let b = npy_f32(&[2, 3], &[0.0; 6]);
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(b.len(), 10 + hlen + 24);
        let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
        assert!(header.contains("'shape': (2, 3)") && header.ends_with('\n'));
    }
}
