//! `tacflow synth`: writes the synthetic sample sequence and its ground truth.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde_json::json;
use tacflow::synth::{press_twist_slide, SyntheticGel};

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
    /// Noise seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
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
        ..SyntheticGel::default()
    };
    let (w, h) = (gel.width as f64, gel.height as f64);
    let lattice = gel.lattice();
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
        "reference_px": lattice,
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
