//! The per-frame CPU cost of the tracker with its contact stage, and the contact counts, on the
//! GelSight Mini press and slide (219 frames of 320 x 240, `../shared/samples` or
//! `TACFLOW_SAMPLES`): decodes every frame first, calibrates on frame 0, then tracks the
//! sequence with `MarkerTracker::process_into` on the CPU backend.
//!
//! ```text
//! cargo build --release -p tacflow --no-default-features --example contact_cost --locked
//! valgrind --tool=callgrind --callgrind-out-file=cg.out target/release/examples/contact_cost
//! callgrind_annotate --inclusive=yes cg.out | grep -E "process_into|cpu::contact::contact |contact::analyse"
//! ```
//!
//! Instruction counts (callgrind) are the measure on a shared machine: divide the inclusive
//! count of `process_into` by 219. The program also prints the frames in contact, with
//! `partial_slip` and with `gross_slip`, and the wall time per frame.

use std::path::PathBuf;

use tacflow::{BackendChoice, MarkerTracker, TactileFrame, TrackerConfig};

/// Frames of the sample sequence.
const FRAMES: usize = 219;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let samples = std::env::var_os("TACFLOW_SAMPLES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/samples"));
    let dir = samples.join("gsmini-press-slide");
    let frames = (0..FRAMES)
        .map(|k| {
            let p = dir.join(format!("frame_{k:04}.png"));
            image::open(&p)
                .map(|i| i.to_rgb8())
                .map_err(|e| format!("{}: {e}", p.display()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let reference = &frames[0];
    let config = TrackerConfig {
        backend: BackendChoice::Cpu,
        ..TrackerConfig::default()
    };
    let mut tracker = MarkerTracker::from_image(reference, &config)?;
    let mut f = TactileFrame::default();
    let (mut contact, mut partial, mut gross) = (0, 0, 0);
    let start = std::time::Instant::now();
    for img in &frames {
        tracker.process_into(img.width(), img.height(), img.as_raw(), &mut f)?;
        contact += f.contact.in_contact as usize;
        partial += f.contact.partial_slip as usize;
        gross += f.contact.gross_slip as usize;
    }
    let per_frame = start.elapsed().as_secs_f64() * 1e3 / frames.len() as f64;
    println!(
        "{} frames: {contact} in contact, {partial} partial_slip, {gross} gross_slip; {per_frame:.3} ms a frame (wall)",
        frames.len()
    );
    Ok(())
}
