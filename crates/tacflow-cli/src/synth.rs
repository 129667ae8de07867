//! `tacflow synth`: writes the synthetic sample sequence and its ground truth.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde_json::json;
use tacflow::{press_twist_slide, Layout, SyntheticGel};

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
}

/// The committed sequence, rewritten by `tacflow synth --force` without `--out`.
const COMMITTED: &str = "samples/synthetic";
/// The most frames: 10000 PNGs of 320x240 are about 1 GB; the committed sequence has 12.
const MAX_FRAMES: u32 = 10_000;

/// The files a run writes into `out`.
fn outputs(out: &Path, frames: u32) -> Vec<PathBuf> {
    let mut v = vec![out.join("ref.png"), out.join("ground_truth.json")];
    v.extend((0..frames).map(|k| out.join(format!("frame_{k:04}.png"))));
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
        if let Some(p) = outputs(&out, a.frames).iter().find(|p| p.exists()) {
            bail!(
                "{} exists; use --force to overwrite the sequence in {}",
                p.display(),
                out.display()
            );
        }
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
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
