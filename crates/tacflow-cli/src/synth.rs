//! `tacflow synth`: writes the synthetic sample sequence and its ground truth.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde_json::json;
use tacflow::{
    press_twist_slide, pressed_gel, Layout, PressKind, SyntheticGel, STICK_TOLERANCE_SPACINGS,
};

/// `--layout`: where the dots sit.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum LayoutArg {
    /// A square lattice.
    Square,
    /// A hexagonal lattice.
    Hex,
    /// Random positions with a minimum distance (hand-made gels).
    Random,
}

impl From<LayoutArg> for Layout {
    fn from(l: LayoutArg) -> Self {
        match l {
            LayoutArg::Square => Layout::Square,
            LayoutArg::Hex => Layout::Hex,
            LayoutArg::Random => Layout::Random,
        }
    }
}

/// `--press`: the pressed shape of a contact sequence.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum PressArg {
    /// A disc.
    Disc,
    /// An ellipse.
    Ellipse,
    /// A ring (a cup's rim).
    Ring,
}

impl From<PressArg> for PressKind {
    fn from(p: PressArg) -> Self {
        match p {
            PressArg::Disc => PressKind::Disc,
            PressArg::Ellipse => PressKind::Ellipse,
            PressArg::Ring => PressKind::Ring,
        }
    }
}

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder (created if missing). Required: without it, `--force` rewrites the
    /// committed samples/synthetic.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Frames after the reference, 2 to 10000.
    #[arg(long, default_value_t = 12)]
    frames: u32,
    /// Overwrite existing files of the sequence (ref.png, frame_NNNN.png,
    /// ground_truth.json) in the output folder.
    #[arg(long)]
    force: bool,
    /// Noise seed (also of the random layout, dot sizes and wear).
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Dot layout.
    #[arg(long, value_enum, default_value_t = LayoutArg::Square)]
    layout: LayoutArg,
    /// Uneven dots: each dot's area is the median's times a factor uniform in
    /// [1 - S, 1 + S] (0 <= S < 1).
    #[arg(long, default_value_t = 0.0)]
    dot_size_spread: f64,
    /// Fraction of dots drawn two to four times the median area instead (0 to 1).
    #[arg(long, default_value_t = 0.0)]
    large_dot_fraction: f64,
    /// Worn gel: fraction of the dots left out (0 to 1).
    #[arg(long, default_value_t = 0.0)]
    missing_fraction: f64,
    /// Instead of the press, twist and slide: a contact sequence of this pressed shape on a
    /// 20 px lattice, with a shading change inside and a drag growing to 10 px over the frames
    /// (a stick core and a slipping annulus), its contact's area, centroid, orientation and
    /// stick ratio in ground_truth.json, and rest_NNNN.png: frames of the gel at rest with new
    /// noise, for the contact threshold. Not with the layout and dot options.
    #[arg(long, value_enum)]
    press: Option<PressArg>,
}

/// Rest frames written with `--press`: the contact threshold measured on 8 frames of new noise
/// is about a third of the bound that the reference alone gives.
const REST_FRAMES: u32 = 8;

/// The committed sequence, rewritten by `tacflow synth --force` without `--out`.
const COMMITTED: &str = "samples/synthetic";
/// The most frames: 10000 PNGs of 320x240 are about 1 GB; the committed sequence has 12.
const MAX_FRAMES: u32 = 10_000;

/// The files a run writes into `out`.
fn outputs(out: &Path, frames: u32, rest: u32) -> Vec<PathBuf> {
    let mut v = vec![out.join("ref.png"), out.join("ground_truth.json")];
    v.extend((0..frames).map(|k| out.join(format!("frame_{k:04}.png"))));
    v.extend((0..rest).map(|k| out.join(format!("rest_{k:04}.png"))));
    v
}

pub fn run(a: SynthArgs) -> Result<ExitCode> {
    anyhow::ensure!(
        (2..=MAX_FRAMES).contains(&a.frames),
        "--frames must be 2 to {MAX_FRAMES}"
    );
    anyhow::ensure!(
        (0.0..1.0).contains(&a.dot_size_spread),
        "--dot-size-spread must be at least 0 and below 1, got {}",
        a.dot_size_spread
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&a.large_dot_fraction),
        "--large-dot-fraction must be between 0 and 1, got {}",
        a.large_dot_fraction
    );
    anyhow::ensure!(
        (0.0..1.0).contains(&a.missing_fraction),
        "--missing-fraction must be at least 0 and below 1, got {}",
        a.missing_fraction
    );
    if a.press.is_some() {
        anyhow::ensure!(
            a.dot_size_spread == 0.0
                && a.large_dot_fraction == 0.0
                && a.missing_fraction == 0.0
                && matches!(a.layout, LayoutArg::Square),
            "--press draws its own gel: no --layout, --dot-size-spread, --large-dot-fraction or --missing-fraction"
        );
        // Never into the committed sequence's folder by default.
        anyhow::ensure!(a.out.is_some(), "--press needs --out DIR");
    }
    let out = match a.out {
        Some(p) => p,
        None if a.force => PathBuf::from(COMMITTED),
        None => bail!(
            "give --out DIR (or --force to rewrite the committed {COMMITTED} from the workspace root)"
        ),
    };
    // Everything is checked before anything is created: a refused run leaves nothing behind.
    if out.exists() && !out.is_dir() {
        bail!("--out {} exists and is not a folder", out.display());
    }
    if !a.force {
        let rest = if a.press.is_some() { REST_FRAMES } else { 0 };
        if let Some(p) = outputs(&out, a.frames, rest).iter().find(|p| p.exists()) {
            bail!(
                "{} exists; use --force to overwrite the sequence in {}",
                p.display(),
                out.display()
            );
        }
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    if let Some(kind) = a.press {
        return write_press(&out, kind.into(), a.frames, a.seed);
    }
    let gel = SyntheticGel {
        seed: a.seed,
        layout: a.layout.into(),
        dot_area_spread: a.dot_size_spread,
        large_dot_fraction: a.large_dot_fraction,
        missing_fraction: a.missing_fraction,
        ..SyntheticGel::default()
    };
    let (w, h) = (gel.width as f64, gel.height as f64);
    let all_dots = gel.dots();
    let lattice = gel.lattice();
    let radii: Vec<f64> = all_dots
        .iter()
        .filter(|d| d.drawn)
        .map(|d| d.radius)
        .collect();
    let worn: Vec<[f64; 2]> = all_dots
        .iter()
        .filter(|d| !d.drawn)
        .map(|d| d.position)
        .collect();
    let reference = gel.render(0, |_, _| (0.0, 0.0));
    let path = out.join("ref.png");
    reference
        .save(&path)
        .with_context(|| format!("writing {}", path.display()))?;
    let mut truth = Vec::new();
    for k in 0..a.frames {
        let field = press_twist_slide(k, a.frames, w, h);
        let img = gel.render(k as u64 + 1, &field);
        let name = format!("frame_{k:04}.png");
        let path = out.join(&name);
        img.save(&path)
            .with_context(|| format!("writing {}", path.display()))?;
        // Ground truth in the sensor frame (x right, z up), px.
        let disp: Vec<[f64; 2]> = lattice
            .iter()
            .map(|p| {
                let (dx, dy) = field(p[0], p[1]);
                [dx, -dy]
            })
            .collect();
        truth.push(json!({"frame": name, "displacement_px": disp}));
    }
    let gt = json!({
        "description": "tacflow synthetic gel: press, counter-clockwise twist and slide to the right, then release",
        "width": gel.width, "height": gel.height, "spacing_px": gel.spacing,
        "dot_radius_px": gel.dot_radius, "noise_levels": gel.noise, "seed": gel.seed,
        "layout": format!("{:?}", a.layout).to_lowercase(),
        "dot_size_spread": gel.dot_area_spread, "large_dot_fraction": gel.large_dot_fraction,
        "missing_fraction": gel.missing_fraction,
        "reference_px": lattice,
        "dot_radii_px": radii,
        "worn_off_px": worn,
        "frames": truth,
    });
    let path = out.join("ground_truth.json");
    std::fs::write(&path, serde_json::to_string_pretty(&gt)?)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {} frames, ref.png and ground_truth.json to {}",
        a.frames,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Saves `img` as `out/name`.
fn save(out: &Path, name: &str, img: &image::RgbImage) -> Result<()> {
    let path = out.join(name);
    img.save(&path)
        .with_context(|| format!("writing {}", path.display()))
}

/// `--press`: the contact sequence of `kind` and its ground truth.
fn write_press(out: &Path, kind: PressKind, frames: u32, seed: u64) -> Result<ExitCode> {
    let gel = SyntheticGel {
        seed,
        ..pressed_gel()
    };
    let full = kind.press();
    let lattice = gel.lattice();
    // The tracker's stick tolerance on this lattice.
    let tolerance = STICK_TOLERANCE_SPACINGS as f64 * gel.spacing;
    save(out, "ref.png", &gel.render(0, |_, _| (0.0, 0.0)))?;
    // Rest frames take noise seeds past the sequence's (frame numbers 100 000 on).
    let rest: Vec<String> = (0..REST_FRAMES)
        .map(|k| {
            let name = format!("rest_{k:04}.png");
            save(
                out,
                &name,
                &gel.render(100_000 + k as u64, |_, _| (0.0, 0.0)),
            )?;
            Ok(name)
        })
        .collect::<Result<_>>()?;
    let mut truth = Vec::new();
    for k in 0..frames {
        let press = full.ramp(k, frames);
        let name = format!("frame_{k:04}.png");
        save(out, &name, &press.render(&gel, k as u64 + 1))?;
        let t = press.truth(&gel, tolerance);
        // Sensor frame (x right, z up), px.
        let disp: Vec<[f64; 2]> = lattice
            .iter()
            .map(|p| {
                let (dx, dy) = press.displacement(p[0], p[1]);
                [dx, -dy]
            })
            .collect();
        truth.push(json!({
            "frame": name,
            "shift_px": [press.shift[0], -press.shift[1]],
            "contact_area_px2": t.area_px2,
            "contact_centroid_px": t.centroid_px,
            "contact_orientation_rad": t.orientation_rad,
            "stick_ratio": t.stick_ratio,
            "displacement_px": disp,
        }));
    }
    let gt = json!({
        "description": format!(
            "tacflow synthetic press: a {} touching the gel, its drag growing over the frames; a stick core moves with it, a slipping annulus less and less",
            kind.name()
        ),
        "press": kind.name(),
        "width": gel.width, "height": gel.height, "spacing_px": gel.spacing,
        "dot_radius_px": gel.dot_radius, "noise_levels": gel.noise, "seed": gel.seed,
        "shading_levels": full.shading,
        "stick_tolerance_px": tolerance,
        "rest_frames": rest,
        "reference_px": lattice,
        "frames": truth,
    });
    let path = out.join("ground_truth.json");
    std::fs::write(&path, serde_json::to_string_pretty(&gt)?)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {frames} frames of a pressed {}, {REST_FRAMES} rest frames, ref.png and ground_truth.json to {}",
        kind.name(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
