//! `tacflow place`: one simulated placing trial (or `--list` the objects).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use serde_json::json;
use tacflow_sim::{self as sim, Method, TrialConfig};

use crate::output::Printer;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Curl and Diff (the paper's method).
    Tactile,
    /// The wrist F/T sensor (the paper's baseline).
    Ft,
    /// Ablation: force control only, no rotation.
    None,
    /// Ablation: the tactile method without Curl.
    TactileNoCurl,
    /// Ablation: the tactile method without Diff.
    TactileNoDiff,
}

impl MethodArg {
    /// The simulator's method.
    pub fn method(self) -> Method {
        match self {
            MethodArg::Tactile => Method::Tactile,
            MethodArg::Ft => Method::Ft,
            MethodArg::None => Method::None,
            MethodArg::TactileNoCurl => Method::TactileNoCurl,
            MethodArg::TactileNoDiff => Method::TactileNoDiff,
        }
    }
}

#[derive(Debug, Args)]
pub struct PlaceArgs {
    /// Object slug (see --list).
    #[arg(long, required_unless_present = "list")]
    object: Option<String>,
    /// Wrench source of the controller.
    #[arg(long, value_enum, default_value = "tactile")]
    method: MethodArg,
    /// Pre-placing roll, tactile frame, degrees.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    roll: f64,
    /// Pre-placing pitch, tactile frame, degrees.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pitch: f64,
    /// Grasp height above the desk, cm (default: the object's own).
    #[arg(long)]
    grasp_height: Option<f64>,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Scale the F/T sensor's white noise (stated: one resolution step; 0: none, still
    /// quantised).
    #[arg(long, default_value_t = 1.0)]
    ft_noise_scale: f64,
    /// Scale the stiffness and weight of the cable across the F/T sensor (0: no cable).
    #[arg(long, default_value_t = 1.0)]
    ft_cable_scale: f64,
    /// End placing early once settled (tolerances above the method's noise floor) instead of
    /// the paper's fixed placing time.
    #[arg(long)]
    early_stop: bool,
    /// Tactile frame rate, Hz.
    #[arg(long, default_value_t = 10.0)]
    tactile_hz: f64,
    /// Draw tilt, Curl, Diff and F_z over time to this PNG (its folder must exist).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write the time series (200 Hz: tilt, Curl, Diff, F_z, the controller's torques, the gels'
    /// twist and shear, the state) to this CSV (its folder must exist).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Overwrite existing --plot and --trace files.
    #[arg(long)]
    force: bool,
    /// Print the result as one JSON object.
    #[arg(long)]
    json: bool,
    /// List the objects and their parameters.
    #[arg(long)]
    list: bool,
    /// Folder of the real GelSight samples (default: TACFLOW_SAMPLES, else ../shared/samples;
    /// the synthetic gel when neither exists).
    #[arg(long)]
    samples: Option<PathBuf>,
}

/// Validated configuration.
pub fn config(a: &PlaceArgs) -> Result<TrialConfig> {
    let reference = crate::samples::sim_reference(a.samples.as_deref())?;
    let slug = a.object.as_deref().unwrap_or_default();
    let grasp = match a.grasp_height {
        Some(cm) if !(cm.is_finite() && (0.2..=20.0).contains(&cm)) => {
            bail!("--grasp-height {cm} cm is outside 0.2..20 cm")
        }
        Some(cm) => Some(cm / 100.0),
        None => None,
    };
    let Some(object) = sim::object_by_slug(slug, grasp) else {
        bail!("unknown object {slug:?}; `tacflow place --list` lists them");
    };
    for (name, v) in [("--roll", a.roll), ("--pitch", a.pitch)] {
        if !(v.is_finite() && v.abs() <= 30.0) {
            bail!("{name} {v} degrees is outside -30..30");
        }
    }
    for (name, v) in [
        ("--ft-noise-scale", a.ft_noise_scale),
        ("--ft-cable-scale", a.ft_cable_scale),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            bail!("{name} must be a non-negative number");
        }
    }
    if !(a.tactile_hz.is_finite() && (1.0..=100.0).contains(&a.tactile_hz)) {
        bail!("--tactile-hz must be within 1..100");
    }
    // Output paths are checked before the simulation, not after it.
    if let Some(p) = &a.plot {
        crate::output::check_output_file("--plot", p, &["png"], a.force)?;
    }
    if let Some(p) = &a.trace {
        crate::output::check_output_file("--trace", p, &[], a.force)?;
    }
    if let (Some(p), Some(t)) = (&a.plot, &a.trace) {
        if p == t {
            bail!("--plot and --trace name the same file {}", p.display());
        }
    }
    let mut c = TrialConfig::new(
        object,
        a.method.method(),
        a.roll,
        a.pitch,
        a.seed,
        reference,
    );
    c.ft_noise = sim::FtNoise::STATED
        .noise_scaled(a.ft_noise_scale)
        .cable_scaled(a.ft_cable_scale);
    c.tactile_rate_hz = a.tactile_hz;
    if a.early_stop {
        c.stop = sim::StopRule::Settled;
    }
    c.record = a.plot.is_some() || a.trace.is_some();
    Ok(c)
}

fn list(out: &mut Printer) -> std::io::Result<()> {
    out.line(format_args!(
        "{:<22} {:<20} {:>7} {:>7} {:>7} {:>7}  {:<44} note",
        "slug", "category", "mass_g", "com_mm", "grasp", "margin", "support polygon"
    ))?;
    let mut all = vec![
        sim::objects::small_rectangular(0.01),
        sim::objects::large_rectangular(0.01),
    ];
    all.extend(sim::table2_objects().into_iter().skip(2));
    for o in all {
        out.line(format_args!(
            "{:<22} {:<20} {:>7.0} {:>7.1} {:>5.1}cm {:>5.1}mm  {:<44} {}",
            o.slug,
            o.category,
            sim::objects::total_mass(&o) * 1000.0,
            o.com_m[2] * 1000.0,
            o.grasp_m[2] * 100.0,
            o.support_margin_m * 1000.0,
            o.support,
            o.note
        ))?;
    }
    Ok(())
}

pub fn run(a: PlaceArgs) -> Result<ExitCode> {
    let mut out = Printer::new();
    if a.list {
        list(&mut out)?;
        out.finish()?;
        return Ok(ExitCode::SUCCESS);
    }
    let cfg = config(&a)?;
    let r = sim::run_trial(&cfg).context("simulating the trial")?;
    if let Some(p) = &a.plot {
        sim::plot::plot_trial(&r, p).with_context(|| format!("plotting to {}", p.display()))?;
    }
    if let Some(p) = &a.trace {
        crate::output::write_file(p, sim::trace_csv(&r.trace).as_bytes())
            .context("writing the trace")?;
    }
    if a.json {
        out.line(format_args!("{}", serde_json::to_string(&json!(r))?))?;
    } else {
        out.line(format_args!(
            "{} / {}: roll error {:.2} deg, pitch error {:.2} deg, toppled {}, ended: {}, gel slip: {} ({:.1} s simulated in {:.1} s)",
            r.object,
            r.method.as_str(),
            r.final_roll_error_deg,
            r.final_pitch_error_deg,
            r.toppled,
            r.end,
            r.slip_time_s
                .map_or("none".to_string(), |t| format!("first at {t:.2} s")),
            r.simulated_s,
            r.wall_s
        ))?;
    }
    out.finish()?;
    Ok(ExitCode::SUCCESS)
}
