//! `tacflow place --plot`: tilt, Curl, Diff and F_z over one trial, as a PNG (plotters, text in
//! the bundled DejaVu Sans, licence in `src/sim/font/LICENSE`).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use tacflow_control::PlacingConfig;

use super::trial::{TrialResult, AFTER_RELEASE_S};

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("font/DejaVuSans.ttf"),
        );
    });
}

fn err(path: &Path, e: impl std::fmt::Display) -> tacflow::TacflowError {
    tacflow::TacflowError::Write {
        path: path.to_path_buf(),
        // plotters' errors borrow the backend; their text is what can be kept.
        source: e.to_string().into(),
    }
}

/// The trial's timeline on the plot's time axis (simulated seconds since the trial began).
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    /// When the controller started (after settle, grasp, lift and tilt), s.
    pub controller_start_s: f64,
    /// When the controller stopped (release or time-out), s.
    pub controller_end_s: f64,
    /// The end of the simulation (after the release and the topple check), s.
    pub end_s: f64,
    /// Each controller state change: time (s) and the new state's name.
    pub transitions: Vec<(f64, &'static str)>,
}

impl Timeline {
    /// The timeline of a recorded trial: the trace covers the controller's steps; the
    /// simulation went on for [`AFTER_RELEASE_S`] after the last one.
    pub fn of(result: &TrialResult) -> Option<Self> {
        let first = result.trace.first()?;
        let last = result.trace.last()?;
        let start = (result.simulated_s - AFTER_RELEASE_S - last.t_s).max(0.0);
        let mut transitions = Vec::new();
        let mut state = first.state;
        transitions.push((start + first.t_s, state));
        for p in &result.trace {
            if p.state != state {
                state = p.state;
                transitions.push((start + p.t_s, state));
            }
        }
        Some(Self {
            controller_start_s: start,
            controller_end_s: start + last.t_s,
            end_s: result.simulated_s.max(start + last.t_s),
            transitions,
        })
    }
}

/// Draws four stacked panels (tilt in degrees; Curl; Diff px; F_z N) against the simulated
/// time in s, from the start of the trial to the end of [`TrialResult::simulated_s`]: grey
/// before the controller starts (settle, grasp, lift, tilt) and after it stops (released,
/// settling, not recorded), a dashed line and the state's name at every controller state
/// change, and the target pushing force F_tz of [`PlacingConfig::default`] in the F_z panel.
pub fn plot_trial(result: &TrialResult, path: &Path) -> tacflow::Result<()> {
    register_font();
    let tr = &result.trace;
    let Some(timeline) = Timeline::of(result) else {
        return Err(err(path, "no time series recorded"));
    };
    let t0 = timeline.controller_start_s;
    let target_force_n = PlacingConfig::default().admittance.target_force_n;
    let root = BitMapBackend::new(path, (900, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((4, 1));
    let t_end = timeline.end_s.max(0.1);
    type Series<'a> = Vec<(String, RGBColor, Vec<(f64, f64)>)>;
    let series: [(String, Series); 4] = [
        (
            "object tilt from stable pose [deg]".into(),
            vec![
                (
                    "roll".into(),
                    RED,
                    tr.iter().map(|p| (t0 + p.t_s, p.roll_deg)).collect(),
                ),
                (
                    "pitch".into(),
                    BLUE,
                    tr.iter().map(|p| (t0 + p.t_s, p.pitch_deg)).collect(),
                ),
            ],
        ),
        (
            "Curl (reference subtracted)".into(),
            vec![(
                "curl".into(),
                MAGENTA,
                tr.iter()
                    .filter_map(|p| Some((t0 + p.t_s, p.curl?)))
                    .collect(),
            )],
        ),
        (
            "Diff [px] (reference subtracted)".into(),
            vec![(
                "diff".into(),
                GREEN,
                tr.iter()
                    .filter_map(|p| Some((t0 + p.t_s, p.diff_px?)))
                    .collect(),
            )],
        ),
        (
            "F_z base frame [N]".into(),
            vec![
                (
                    "F_z".into(),
                    BLACK,
                    tr.iter().map(|p| (t0 + p.t_s, p.force_z_n)).collect(),
                ),
                (
                    format!("target F_tz {target_force_n} N"),
                    RGBColor(230, 120, 0),
                    vec![(0.0, target_force_n), (t_end, target_force_n)],
                ),
            ],
        ),
    ];
    let grey = RGBColor(225, 225, 225);
    let state_colour = RGBColor(120, 120, 120);
    for (panel, (area, (title, lines))) in panels.iter().zip(series.iter()).enumerate() {
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for (_, _, pts) in lines {
            for &(_, v) in pts {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if lo > hi {
            (lo, hi) = (-1.0, 1.0);
        }
        let pad = ((hi - lo) * 0.1).max(1e-3);
        let (lo, hi) = (lo - pad, hi + pad);
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{title} - {} / {}", result.object, result.method.as_str()),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(|e| err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("simulated time [s]")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| err(path, e))?;
        // Before and after the controller: grey.
        for (a, b) in [(0.0, t0), (timeline.controller_end_s, t_end)] {
            if b > a {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, lo), (b, hi)],
                        grey.filled(),
                    )))
                    .map_err(|e| err(path, e))?;
            }
        }
        // State changes: a dashed line each, named in the top panel.
        for &(t, state) in &timeline.transitions {
            chart
                .draw_series(DashedLineSeries::new(
                    [(t, lo), (t, hi)],
                    4,
                    4,
                    state_colour.stroke_width(1),
                ))
                .map_err(|e| err(path, e))?;
            if panel == 0 {
                chart
                    .draw_series(std::iter::once(Text::new(
                        state.to_string(),
                        (t, hi),
                        ("sans-serif", 12).into_font().color(&state_colour),
                    )))
                    .map_err(|e| err(path, e))?;
            }
        }
        if panel == 0 {
            let label = ("sans-serif", 12).into_font().color(&state_colour);
            for (text, t) in [
                ("settle, grasp, lift, tilt", 0.0),
                ("released", timeline.controller_end_s),
            ] {
                chart
                    .draw_series(std::iter::once(Text::new(
                        text.to_string(),
                        (t, lo + 0.08 * (hi - lo)),
                        label.clone(),
                    )))
                    .map_err(|e| err(path, e))?;
            }
        }
        for (name, colour, pts) in lines {
            let c = *colour;
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c))
                .map_err(|e| err(path, e))?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], c));
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trial::{Method, TracePoint};

    fn point(t_s: f64, state: &'static str) -> TracePoint {
        TracePoint {
            t_s,
            roll_deg: 0.0,
            pitch_deg: 0.0,
            curl: None,
            diff_px: None,
            force_z_n: 0.0,
            force_xy_n: [0.0; 2],
            torque_ee_nm: [0.0; 2],
            gel_twist_rad: [0.0; 2],
            gel_shear_z_m: [0.0; 2],
            slipping: false,
            friction_use: 0.0,
            state,
            tactile_refused: None,
            tactile_flags: Default::default(),
        }
    }

    fn result(trace: Vec<TracePoint>, simulated_s: f64) -> TrialResult {
        TrialResult {
            object: "box".into(),
            method: Method::Tactile,
            seed: 0,
            initial_roll_deg: 0.0,
            initial_pitch_deg: 0.0,
            final_roll_error_deg: 0.0,
            final_pitch_error_deg: 0.0,
            released_lean_deg: 0.0,
            max_grasped_lean_deg: 0.0,
            toppled: false,
            success_1deg: true,
            success_2deg: true,
            end: "settled".into(),
            stop: crate::trial::StopRule::FixedTime,
            contact_time_s: None,
            place_duration_s: 0.0,
            slip_time_s: None,
            slipped_before_hold: false,
            max_friction_use: 0.0,
            noise_floor: [0.0; 2],
            stop_tolerance: [0.0; 2],
            simulated_s,
            wall_s: 0.0,
            tactile_frames: 0,
            tactile_source: String::new(),
            trace,
        }
    }

    #[test]
    fn the_timeline_spans_the_whole_simulation_and_names_every_state_change() {
        let trace = vec![
            point(0.0, "hold"),
            point(0.5, "hold"),
            point(0.505, "descend"),
            point(2.0, "place"),
            point(4.0, "release"),
        ];
        // 1.5 s of settle, grasp, lift and tilt before the controller, AFTER_RELEASE_S after it.
        let r = result(trace, 1.5 + 4.0 + AFTER_RELEASE_S);
        let t = Timeline::of(&r).unwrap();
        assert!((t.controller_start_s - 1.5).abs() < 1e-9, "{t:?}");
        assert!((t.controller_end_s - 5.5).abs() < 1e-9, "{t:?}");
        assert_eq!(t.end_s, r.simulated_s);
        let names: Vec<&str> = t.transitions.iter().map(|x| x.1).collect();
        assert_eq!(names, ["hold", "descend", "place", "release"]);
        assert!((t.transitions[1].0 - 2.005).abs() < 1e-9);
        assert!(Timeline::of(&result(Vec::new(), 3.0)).is_none());
    }
}
