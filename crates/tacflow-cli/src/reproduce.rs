//! `tacflow reproduce`: the paper's Table I or II in the simulator, beside the paper's figures.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Args;
use tacflow_sim::table::{self, Job};
use tacflow_sim::{FtNoise, Method, StopRule};

use crate::output::Printer;

#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Which table: 1 (grasp height and support polygon) or 2 (18 objects).
    #[arg(long)]
    table: u32,
    /// Methods to run, comma-separated: tactile, ft (the paper's two) and the ablations none
    /// (force control only, no rotation), tactile-no-curl, tactile-no-diff.
    #[arg(long, value_delimiter = ',', default_value = "tactile,ft")]
    methods: Vec<String>,
    /// End placing early once settled (tolerances above each method's noise floor) instead of
    /// the paper's fixed placing time.
    #[arg(long)]
    early_stop: bool,
    /// Trials per object and method (the paper: 10).
    #[arg(long, default_value_t = 10)]
    trials: usize,
    /// First seed; trial i uses seed + i.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write every trial to this CSV file (its folder must exist).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Overwrite an existing --csv file.
    #[arg(long)]
    force: bool,
    /// Also run the F/T baseline with the sensor's white noise scaled by each factor
    /// (comma-separated, e.g. 0,1,3; the cable at its stated level) and print success per
    /// factor.
    #[arg(long, value_delimiter = ',')]
    ft_noise_sweep: Vec<f64>,
    /// Also run the F/T baseline with the cable's stiffness and weight scaled by each factor
    /// (comma-separated, e.g. 0,1,3,10; the noise at its stated level).
    #[arg(long, value_delimiter = ',')]
    ft_cable_sweep: Vec<f64>,
    /// Worker threads (results do not depend on it).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Folder of the real GelSight samples (default: TACFLOW_SAMPLES, else ../shared/samples;
    /// the synthetic gel when neither exists).
    #[arg(long)]
    samples: Option<PathBuf>,
    /// Run only the rows of these objects (slugs as `place --list` prints them,
    /// comma-separated; default: every row). The trials keep their seeds and tilts.
    #[arg(long, value_delimiter = ',')]
    objects: Vec<String>,
}

/// One F/T sweep: its heading, its factors, and the sensor model at a factor.
type Sweep<'a> = (&'static str, &'a Vec<f64>, fn(f64) -> FtNoise);

pub fn run(a: ReproduceArgs) -> Result<ExitCode> {
    let mut rows = match a.table {
        1 => table::table1_rows(),
        2 => table::table2_rows(),
        t => bail!("--table {t}: the paper has tables 1 and 2"),
    };
    if !a.objects.is_empty() {
        for slug in &a.objects {
            if !rows.iter().any(|r| r.object.slug == slug.trim()) {
                let mut known: Vec<&str> = rows.iter().map(|r| r.object.slug).collect();
                known.dedup();
                bail!(
                    "--objects: table {} has no object {slug:?}; its objects: {}",
                    a.table,
                    known.join(", ")
                );
            }
        }
        rows.retain(|r| a.objects.iter().any(|s| s.trim() == r.object.slug));
    }
    if a.trials == 0 || a.trials > 1000 {
        bail!("--trials must be within 1..1000");
    }
    for (name, sweep) in [
        ("--ft-noise-sweep", &a.ft_noise_sweep),
        ("--ft-cable-sweep", &a.ft_cable_sweep),
    ] {
        if sweep.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
            bail!("{name} factors must be non-negative numbers");
        }
    }
    if a.threads == 0 || a.threads > 256 {
        bail!("--threads must be within 1..256");
    }
    // Checked before hours of trials, not after them.
    if let Some(p) = &a.csv {
        crate::output::check_output_file("--csv", p, &[], a.force)?;
    }
    let mut methods = Vec::new();
    for name in &a.methods {
        let Some(m) = Method::from_name(name.trim()) else {
            bail!(
                "--methods: unknown method {name:?}; known: {}",
                Method::ALL.map(Method::as_str).join(", ")
            );
        };
        if !methods.contains(&m) {
            methods.push(m);
        }
    }
    if methods.is_empty() {
        bail!("--methods: name at least one method");
    }
    let stop = if a.early_stop {
        StopRule::Settled
    } else {
        StopRule::FixedTime
    };
    let reference = crate::samples::sim_reference(a.samples.as_deref())?;
    // A closed stdout (`| head`) stops the printing, not the run: the CSV is still written.
    let mut out = Printer::new();
    let t0 = std::time::Instant::now();
    let plan = table::Plan {
        table: a.table,
        methods,
        trials: a.trials,
        seed0: a.seed,
        ft_noise: FtNoise::STATED,
        stop,
    };
    let jobs = table::jobs(&plan, &rows, &reference);
    let results = table::run_jobs(&jobs, a.threads).context("running the trials")?;
    let n = FtNoise::STATED;
    let title = format!(
        "Table {} (simulated, {} trials per row and method, seeds {}..{}; {}; F/T noise {} N / {} N m, cable x{}; reference frame {})",
        if a.table == 1 { "I" } else { "II" },
        a.trials,
        a.seed,
        a.seed + a.trials as u64 - 1,
        match stop {
            StopRule::FixedTime => "fixed placing time",
            StopRule::Settled => "early stop when settled",
        },
        n.force_sigma_n,
        n.torque_sigma_nm,
        n.cable_scale,
        reference.source,
    );
    out.write(format_args!(
        "{}",
        table::format_table(&title, &rows, &jobs, &results)
    ))?;
    let mut all_jobs: Vec<Job> = jobs;
    let mut all_results = results;
    let sweeps: [Sweep; 2] = [
        (
            "F/T noise sweep (F/T baseline; factor x the stated white noise, stated cable)",
            &a.ft_noise_sweep,
            |f| FtNoise::STATED.noise_scaled(f),
        ),
        (
            "F/T cable sweep (F/T baseline; factor x the stated cable's stiffness and weight, stated noise)",
            &a.ft_cable_sweep,
            |f| FtNoise::STATED.cable_scaled(f),
        ),
    ];
    for (what, factors, noise_of) in sweeps {
        if factors.is_empty() {
            continue;
        }
        out.line(format_args!(
            "\n{what}: <1 deg, <2 deg, toppled, mean error"
        ))?;
        for &f in factors {
            let sweep = table::Plan {
                methods: vec![Method::Ft],
                ft_noise: noise_of(f),
                ..plan.clone()
            };
            let jobs: Vec<Job> = table::jobs(&sweep, &rows, &reference);
            let results = table::run_jobs(&jobs, a.threads).context("running the sweep")?;
            for (ri, row) in rows.iter().enumerate() {
                let rs: Vec<_> = jobs
                    .iter()
                    .zip(&results)
                    .filter(|(j, _)| j.row == ri)
                    .map(|(_, r)| r)
                    .collect();
                let c = table::cell(&rs);
                out.line(format_args!(
                    "  x{f:<4} {:<38} {:>2}/{} {:>2}/{} {:>2} {:>6.2} deg",
                    row.label, c.below1, c.n, c.below2, c.n, c.toppled, c.mean_error_deg
                ))?;
            }
            all_jobs.extend(jobs);
            all_results.extend(results);
        }
    }
    if let Some(p) = &a.csv {
        crate::output::write_file(p, table::csv(&rows, &all_jobs, &all_results).as_bytes())?;
    }
    eprintln!(
        "{} trials in {:.1} s",
        all_results.len(),
        t0.elapsed().as_secs_f64()
    );
    out.finish()?;
    Ok(ExitCode::SUCCESS)
}
