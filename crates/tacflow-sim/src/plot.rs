//! `tacflow place --plot`: tilt, Curl, Diff and F_z over one trial, as a PNG (plotters, text in
//! the bundled DejaVu Sans, licence in `src/sim/font/LICENSE`).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use super::trial::TrialResult;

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

/// Draws four stacked panels (tilt in degrees; Curl; Diff px; F_z N) against time in s.
pub fn plot_trial(result: &TrialResult, path: &Path) -> tacflow::Result<()> {
    register_font();
    let tr = &result.trace;
    if tr.is_empty() {
        return Err(err(path, "no time series recorded"));
    }
    let root = BitMapBackend::new(path, (900, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((4, 1));
    let t_end = tr.last().map_or(1.0, |p| p.t_s).max(0.1);
    type Series<'a> = Vec<(&'a str, RGBColor, Vec<(f64, f64)>)>;
    let series: [(String, Series); 4] = [
        (
            "object tilt from stable pose [deg]".into(),
            vec![
                (
                    "roll",
                    RED,
                    tr.iter().map(|p| (p.t_s, p.roll_deg)).collect(),
                ),
                (
                    "pitch",
                    BLUE,
                    tr.iter().map(|p| (p.t_s, p.pitch_deg)).collect(),
                ),
            ],
        ),
        (
            "Curl (reference subtracted)".into(),
            vec![(
                "curl",
                MAGENTA,
                tr.iter().filter_map(|p| Some((p.t_s, p.curl?))).collect(),
            )],
        ),
        (
            "Diff [px] (reference subtracted)".into(),
            vec![(
                "diff",
                GREEN,
                tr.iter()
                    .filter_map(|p| Some((p.t_s, p.diff_px?)))
                    .collect(),
            )],
        ),
        (
            "F_z base frame [N]".into(),
            vec![(
                "F_z",
                BLACK,
                tr.iter().map(|p| (p.t_s, p.force_z_n)).collect(),
            )],
        ),
    ];
    for (area, (title, lines)) in panels.iter().zip(series.iter()) {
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
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{title} - {} / {}", result.object, result.method.as_str()),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|e| err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| err(path, e))?;
        for (name, colour, pts) in lines {
            let c = *colour;
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c))
                .map_err(|e| err(path, e))?
                .label(*name)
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
