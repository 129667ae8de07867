//! `tacflow synth`: writes the synthetic sample sequence and its ground truth.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use tacflow::synth::{press_twist_slide, SyntheticGel};

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder (created if missing).
    #[arg(long, default_value = "samples/synthetic")]
    out: PathBuf,
    /// Frames after the reference.
    #[arg(long, default_value_t = 12)]
    frames: u32,
    /// Noise seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
}

pub fn run(a: SynthArgs) -> Result<ExitCode> {
    anyhow::ensure!(a.frames >= 2, "--frames must be at least 2");
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let gel = SyntheticGel {
        seed: a.seed,
        ..SyntheticGel::default()
    };
    let (w, h) = (gel.width as f64, gel.height as f64);
    let lattice = gel.lattice();
    let reference = gel.render(0, |_, _| (0.0, 0.0));
    let path = a.out.join("ref.png");
    reference
        .save(&path)
        .with_context(|| format!("writing {}", path.display()))?;
    let mut truth = Vec::new();
    for k in 0..a.frames {
        let field = press_twist_slide(k, a.frames, w, h);
        let img = gel.render(k as u64 + 1, &field);
        let name = format!("frame_{k:04}.png");
        let path = a.out.join(&name);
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
    let path = a.out.join("ground_truth.json");
    std::fs::write(&path, serde_json::to_string_pretty(&gt)?)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {} frames, ref.png and ground_truth.json to {}",
        a.frames,
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
