//! The paper's Tables I and II in the simulator, beside the paper's own figures, and the F/T
//! noise sweep.
//!
//! Columns as the paper's: roll, pitch and all (roll and pitch pooled) error as mean +- std over
//! the trials, shown only when every trial ended below 2 degrees and did not topple ("-"
//! otherwise, as the paper does); counts of trials below 1 and 2 degrees (both axes, not
//! toppled).

use std::fmt::Write as _;

use tacflow::SplitMix64;

use super::ft::FtNoise;
use super::objects::{large_rectangular, small_rectangular, table2_objects, ObjectSpec};
use super::tactile::ReferenceFrame;
use super::trial::{run_trial, Method, StopRule, TrialConfig, TrialResult};

/// The paper's figures for one row and method: roll, pitch, all ("-" where the paper has none),
/// counts < 1 and < 2 degrees out of 10.
#[derive(Clone, Copy, Debug)]
pub struct PaperCell {
    /// Roll error, mean±std degrees, or "-".
    pub roll: &'static str,
    /// Pitch error, mean±std degrees, or "-".
    pub pitch: &'static str,
    /// Pooled error, mean±std degrees, or "-".
    pub all: &'static str,
    /// Trials below 1 degree, of 10.
    pub below1: u32,
    /// Trials below 2 degrees, of 10.
    pub below2: u32,
}

const fn c(
    roll: &'static str,
    pitch: &'static str,
    all: &'static str,
    b1: u32,
    b2: u32,
) -> PaperCell {
    PaperCell {
        roll,
        pitch,
        all,
        below1: b1,
        below2: b2,
    }
}

const NONE: fn(u32, u32) -> PaperCell = |b1, b2| c("-", "-", "-", b1, b2);

/// One row of a table: the object setup and the paper's tactile and F/T figures.
#[derive(Clone, Debug)]
pub struct Row {
    /// The paper's row label.
    pub label: String,
    /// The simulated object.
    pub object: ObjectSpec,
    /// The paper's tactile figures.
    pub paper_tactile: PaperCell,
    /// The paper's F/T figures.
    pub paper_ft: PaperCell,
}

/// Table I: the blocks at 1.0 and 2.5 cm (copied from the paper's Table I).
pub fn table1_rows() -> Vec<Row> {
    let t = |l: &str, o, pt, pf| Row {
        label: l.into(),
        object: o,
        paper_tactile: pt,
        paper_ft: pf,
    };
    vec![
        t(
            "Large rectangular 1.0 cm",
            large_rectangular(0.01),
            c("0.4±0.2", "0.2±0.2", "0.3±0.2", 10, 10),
            c("0.4±0.2", "0.2±0.2", "0.3±0.2", 10, 10),
        ),
        t(
            "Large rectangular 2.5 cm",
            large_rectangular(0.025),
            c("0.4±0.3", "0.2±0.1", "0.3±0.2", 10, 10),
            c("0.3±0.2", "0.3±0.2", "0.3±0.2", 10, 10),
        ),
        t(
            "Small rectangular 1.0 cm",
            small_rectangular(0.01),
            c("0.3±0.1", "0.1±0.1", "0.2±0.2", 10, 10),
            NONE(6, 6),
        ),
        t(
            "Small rectangular 2.5 cm",
            small_rectangular(0.025),
            c("0.3±0.2", "0.1±0.1", "0.2±0.2", 10, 10),
            NONE(0, 0),
        ),
    ]
}

/// Table II: the 18 objects (figures copied from the paper's Table II).
pub fn table2_rows() -> Vec<Row> {
    let paper: [(PaperCell, PaperCell); 18] = [
        (c("0.4±0.2", "0.1±0.1", "0.2±0.2", 10, 10), NONE(2, 2)),
        (
            c("0.4±0.3", "0.3±0.2", "0.4±0.3", 10, 10),
            c("0.4±0.2", "0.4±0.3", "0.4±0.2", 10, 10),
        ),
        (c("0.4±0.2", "0.2±0.1", "0.3±0.2", 10, 10), NONE(7, 7)),
        (c("0.2±0.2", "0.1±0.1", "0.2±0.1", 10, 10), NONE(6, 7)),
        (c("0.2±0.2", "0.3±0.1", "0.3±0.2", 10, 10), NONE(4, 4)),
        (
            c("0.2±0.1", "0.2±0.1", "0.2±0.1", 10, 10),
            c("0.3±0.2", "0.1±0.1", "0.2±0.2", 10, 10),
        ),
        (c("0.4±0.3", "0.2±0.1", "0.3±0.2", 10, 10), NONE(1, 1)),
        (c("0.7±0.5", "0.2±0.1", "0.4±0.5", 8, 10), NONE(0, 0)),
        (c("0.3±0.2", "0.9±0.1", "0.6±0.3", 10, 10), NONE(6, 6)),
        (c("0.2±0.2", "0.2±0.1", "0.2±0.2", 10, 10), NONE(0, 0)),
        (
            c("0.2±0.2", "0.2±0.1", "0.2±0.1", 10, 10),
            c("0.2±0.2", "0.1±0.1", "0.2±0.1", 10, 10),
        ),
        (c("0.4±0.2", "0.2±0.1", "0.3±0.2", 10, 10), NONE(2, 2)),
        (c("0.3±0.2", "0.2±0.1", "0.2±0.2", 10, 10), NONE(1, 1)),
        (c("0.4±0.3", "0.4±0.2", "0.4±0.2", 10, 10), NONE(4, 4)),
        (
            c("0.1±0.1", "0.6±0.2", "0.3±0.3", 10, 10),
            c("0.2±0.2", "0.5±0.2", "0.3±0.2", 10, 10),
        ),
        (
            c("0.4±0.2", "0.1±0.1", "0.3±0.2", 10, 10),
            c("0.3±0.2", "0.1±0.1", "0.2±0.2", 10, 10),
        ),
        (c("0.4±0.2", "0.2±0.2", "0.3±0.2", 10, 10), NONE(0, 0)),
        (c("0.4±0.3", "0.2±0.2", "0.3±0.2", 10, 10), NONE(4, 5)),
    ];
    table2_objects()
        .into_iter()
        .zip(paper)
        .map(|(o, (pt, pf))| Row {
            label: format!("{} / {}", o.category, o.name),
            object: o,
            paper_tactile: pt,
            paper_ft: pf,
        })
        .collect()
}

/// Table I's tilt: 10 degrees in roll and pitch.
pub fn table1_tilt(_seed: u64) -> (f64, f64) {
    (10.0, 10.0)
}

/// Table II's tilt for an object: each axis `sign * N(mean, 1)` degrees, the sign uniform where
/// the paper draws it, fixed where it does not (the Joint).
pub fn table2_tilt(o: &ObjectSpec, seed: u64) -> (f64, f64) {
    let mut rng = SplitMix64(seed ^ 0x7117_7117);
    let mut axis = |mean: f64, random_sign: bool| {
        let sign = if random_sign && rng.uniform() < 0.5 {
            -1.0
        } else {
            1.0
        };
        sign * (mean + rng.normal())
    };
    let t = o.tilt;
    let roll = axis(t.roll_mean_deg, t.roll_random_sign);
    let pitch = axis(t.pitch_mean_deg, t.pitch_random_sign);
    (roll, pitch)
}

/// One job of a table run.
#[derive(Clone, Debug)]
pub struct Job {
    /// Index into the table's rows.
    pub row: usize,
    /// Trial number within its row and method.
    pub trial: usize,
    /// The trial.
    pub config: TrialConfig,
}

/// What a table run is: which table, methods, trials, seeds, F/T noise and stop rule.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// 1 or 2.
    pub table: u32,
    /// The methods, in the order given.
    pub methods: Vec<Method>,
    /// Trials per row and method.
    pub trials: usize,
    /// Trial `i` uses seed `seed0 + i`.
    pub seed0: u64,
    /// The F/T model's noise and cable levels.
    pub ft_noise: FtNoise,
    /// When placing ends.
    pub stop: StopRule,
}

/// The trials of a table: `trials` per row and method, seeds `seed0 + trial` (the same seeds,
/// so the same tilts, for every method).
pub fn jobs(plan: &Plan, rows: &[Row], reference: &std::sync::Arc<ReferenceFrame>) -> Vec<Job> {
    let Plan {
        table,
        ref methods,
        trials,
        seed0,
        ft_noise,
        stop,
    } = *plan;
    let mut v = Vec::new();
    for (ri, row) in rows.iter().enumerate() {
        for &method in methods.iter() {
            for t in 0..trials {
                let seed = seed0 + t as u64;
                let (roll, pitch) = if table == 1 {
                    table1_tilt(seed)
                } else {
                    table2_tilt(&row.object, seed)
                };
                let mut config = TrialConfig::new(
                    row.object.clone(),
                    method,
                    roll,
                    pitch,
                    seed,
                    reference.clone(),
                );
                config.ft_noise = ft_noise;
                config.stop = stop;
                v.push(Job {
                    row: ri,
                    trial: t,
                    config,
                });
            }
        }
    }
    v
}

/// Runs jobs on `threads` threads; results in job order. Each trial is independent and seeded,
/// so the thread count does not change any result.
pub fn run_jobs(jobs: &[Job], threads: usize) -> tacflow::Result<Vec<TrialResult>> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out: Vec<std::sync::Mutex<Option<tacflow::Result<TrialResult>>>> =
        jobs.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if i >= jobs.len() {
                    break;
                }
                let r = run_trial(&jobs[i].config);
                *out[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
            });
        }
    });
    out.into_iter()
        .map(|m| {
            m.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .unwrap_or_else(|| Err(tacflow::TacflowError::Config("trial not run".into())))
        })
        .collect()
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Our figures for one row and method.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Roll error mean±std, degrees ("-" unless every trial is below 2 degrees, upright).
    pub roll: String,
    /// Pitch error, as `roll`.
    pub pitch: String,
    /// Pooled error, as `roll`.
    pub all: String,
    /// Trials below 1 degree on both axes, upright.
    pub below1: usize,
    /// Trials below 2 degrees on both axes, upright.
    pub below2: usize,
    /// Trials that toppled.
    pub toppled: usize,
    /// Trials.
    pub n: usize,
    /// Trials in which a gel slipped (reached its friction limit) at least once.
    pub slipped: usize,
    /// Mean of the pooled roll and pitch errors over every trial, degrees (toppled included).
    pub mean_error_deg: f64,
}

/// Our figures over some trials.
pub fn cell(results: &[&TrialResult]) -> Cell {
    let roll: Vec<f64> = results.iter().map(|r| r.final_roll_error_deg).collect();
    let pitch: Vec<f64> = results.iter().map(|r| r.final_pitch_error_deg).collect();
    let all: Vec<f64> = roll.iter().chain(&pitch).copied().collect();
    let shown = results.iter().all(|r| r.success_2deg);
    let f = |v: &[f64]| {
        if shown {
            let (m, s) = mean_std(v);
            format!("{m:.1}±{s:.1}")
        } else {
            "-".into()
        }
    };
    Cell {
        roll: f(&roll),
        pitch: f(&pitch),
        all: f(&all),
        below1: results.iter().filter(|r| r.success_1deg).count(),
        below2: results.iter().filter(|r| r.success_2deg).count(),
        toppled: results.iter().filter(|r| r.toppled).count(),
        slipped: results.iter().filter(|r| r.slip_time_s.is_some()).count(),
        n: results.len(),
        mean_error_deg: mean_std(&all).0,
    }
}

/// The methods present in `jobs`, in [`Method::ALL`]'s order.
pub fn methods_in(jobs: &[Job]) -> Vec<Method> {
    Method::ALL
        .into_iter()
        .filter(|m| jobs.iter().any(|j| j.config.method == *m))
        .collect()
}

/// The results of one row and method.
pub fn results_of<'a>(
    jobs: &[Job],
    results: &'a [TrialResult],
    row: usize,
    method: Method,
) -> Vec<&'a TrialResult> {
    jobs.iter()
        .zip(results)
        .filter(|(j, _)| j.row == row && j.config.method == method)
        .map(|(_, r)| r)
        .collect()
}

/// The table as text: one block per method present in `jobs` (the paper's methods first, then
/// the ablations), each row with our figures and the paper's (the paper has none for the
/// ablations: "n/a"). Every column is as wide as its widest cell, so long object names keep the
/// columns aligned. Rows whose stand-in differs from the paper's object are marked `*`, the
/// reason listed under the table.
pub fn format_table(title: &str, rows: &[Row], jobs: &[Job], results: &[TrialResult]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{title}");
    for method in methods_in(jobs) {
        let _ = writeln!(s, "\nmethod: {method}");
        let mut cells: Vec<Vec<String>> = vec![[
            "object", "|", "roll", "pitch", "all", "<1", "<2", "topl", "slip", "|", "paper:",
            "roll", "pitch", "all", "<1", "<2",
        ]
        .iter()
        .map(|c| c.to_string())
        .collect()];
        for (ri, row) in rows.iter().enumerate() {
            let rs = results_of(jobs, results, ri, method);
            if rs.is_empty() {
                continue;
            }
            let c = cell(&rs);
            let paper = match method {
                Method::Tactile => Some(&row.paper_tactile),
                Method::Ft => Some(&row.paper_ft),
                _ => None,
            };
            let (pr, pp, pa, p1, p2) = match paper {
                Some(p) => (
                    p.roll.to_string(),
                    p.pitch.to_string(),
                    p.all.to_string(),
                    format!("{}/10", p.below1),
                    format!("{}/10", p.below2),
                ),
                None => (
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                ),
            };
            let label = match row.object.changed {
                Some(_) => format!("{} *", row.label),
                None => row.label.clone(),
            };
            cells.push(vec![
                label,
                "|".into(),
                c.roll,
                c.pitch,
                c.all,
                format!("{}/{}", c.below1, c.n),
                format!("{}/{}", c.below2, c.n),
                c.toppled.to_string(),
                c.slipped.to_string(),
                "|".into(),
                "paper:".into(),
                pr,
                pp,
                pa,
                p1,
                p2,
            ]);
        }
        // The object name and the separators read left-aligned, the figures right-aligned.
        let left = |col: usize| col < 2 || col == 9 || col == 10;
        for line in align_columns(&cells, left) {
            let _ = writeln!(s, "{line}");
        }
    }
    let changed: Vec<&Row> = rows.iter().filter(|r| r.object.changed.is_some()).collect();
    if !changed.is_empty() {
        let _ = writeln!(s, "\n* stand-in differs from the paper's object:");
        for r in changed {
            let _ = writeln!(s, "  {}: {}", r.label, r.object.changed.unwrap_or_default());
        }
    }
    s
}

/// Pads every column to its widest cell (counted in characters: "±" is one) and joins the
/// cells with one space; `left(col)` says which columns are left-aligned.
pub fn align_columns(rows: &[Vec<String>], left: impl Fn(usize) -> bool) -> Vec<String> {
    let columns = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..columns)
        .map(|c| {
            rows.iter()
                .filter_map(|r| r.get(c))
                .map(|cell| cell.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    rows.iter()
        .map(|r| {
            let padded: Vec<String> = r
                .iter()
                .enumerate()
                .map(|(c, cell)| {
                    let w = widths[c];
                    if left(c) {
                        format!("{cell:<w$}")
                    } else {
                        format!("{cell:>w$}")
                    }
                })
                .collect();
            padded.join(" ").trim_end().to_string()
        })
        .collect()
}

/// Every trial as CSV (header + one line per trial). `method` is one of [`Method::as_str`];
/// `end` is "time", "settled", "toppled" or "fault: ..."; `slip_time_s` is empty when no gel
/// reached its friction limit after the hold.
pub fn csv(rows: &[Row], jobs: &[Job], results: &[TrialResult]) -> String {
    let mut s = String::from(
        "row,object,changed,grasp_height_m,method,trial,seed,initial_roll_deg,initial_pitch_deg,final_roll_error_deg,final_pitch_error_deg,released_lean_deg,max_grasped_lean_deg,toppled,success_1deg,success_2deg,end,stop_rule,contact_time_s,place_duration_s,slip_time_s,slipped_before_hold,max_friction_use,noise_floor_0,noise_floor_1,stop_tolerance_0,stop_tolerance_1,simulated_s,wall_s,tactile_frames,ft_force_sigma_n,ft_torque_sigma_nm,ft_cable_scale,gel_modulus_pa,gel_thickness_m,grip_force_n\n",
    );
    for (j, r) in jobs.iter().zip(results) {
        let n = j.config.ft_noise;
        let g = j.config.gel;
        let opt = |v: Option<f64>| v.map_or(String::new(), |t| format!("{t:.3}"));
        let _ = writeln!(
            s,
            "\"{}\",{},{},{},{},{},{},{:.3},{:.3},{:.4},{:.4},{:.3},{:.3},{},{},{},\"{}\",{},{},{:.3},{},{},{:.3},{:.6},{:.6},{:.6},{:.6},{:.3},{:.3},{},{},{},{},{},{},{}",
            rows[j.row].label,
            r.object,
            j.config.object.changed.is_some(),
            j.config.object.grasp_m[2],
            r.method.as_str(),
            j.trial,
            r.seed,
            r.initial_roll_deg,
            r.initial_pitch_deg,
            r.final_roll_error_deg,
            r.final_pitch_error_deg,
            r.released_lean_deg,
            r.max_grasped_lean_deg,
            r.toppled,
            r.success_1deg,
            r.success_2deg,
            r.end.replace('"', "'"),
            match r.stop {
                StopRule::FixedTime => "fixed-time",
                StopRule::Settled => "settled",
            },
            opt(r.contact_time_s),
            r.place_duration_s,
            opt(r.slip_time_s),
            r.slipped_before_hold,
            r.max_friction_use,
            r.noise_floor[0],
            r.noise_floor[1],
            r.stop_tolerance[0],
            r.stop_tolerance[1],
            r.simulated_s,
            r.wall_s,
            r.tactile_frames,
            n.force_sigma_n,
            n.torque_sigma_nm,
            n.cable_scale,
            g.youngs_modulus_pa,
            g.thickness_m,
            g.grip_force_n,
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_line_up_whatever_the_label_length() {
        let rows: Vec<Vec<String>> = [
            vec!["object", "method", "|", "roll", "<1"],
            vec![
                "Large rectangular 1.0 cm",
                "tactile",
                "|",
                "0.0±0.0",
                "10/10",
            ],
            vec![
                "Non-surface contact / Conversion connector",
                "ft",
                "|",
                "-",
                "2/10",
            ],
        ]
        .iter()
        .map(|r| r.iter().map(|c| c.to_string()).collect())
        .collect();
        let lines = align_columns(&rows, |c| c < 3);
        // The separator and the last column end at the same character on every line.
        let bar: Vec<usize> = lines
            .iter()
            .map(|l| l.chars().position(|c| c == '|').unwrap())
            .collect();
        assert!(bar.iter().all(|&b| b == bar[0]), "{lines:#?}");
        let len: Vec<usize> = lines.iter().map(|l| l.chars().count()).collect();
        assert!(len.iter().all(|&n| n == len[0]), "{lines:#?}");
        assert!(lines[1].contains("tactile |"), "{lines:#?}");
        assert!(lines[2].ends_with(" 2/10"));
    }
}
