//! Plots of simulation results as SVG: one panel per group of signals, stacked,
//! sharing the time axis. Written through [`crate::files`] like the CSV.

use std::path::Path;

use plotters::prelude::*;

use crate::SimResult;

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Checks that `path` names a plot format that can be written (SVG), before a run
/// whose plot it is starts.
pub fn check_format(path: &Path) -> Result<(), String> {
    match path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .as_deref()
    {
        None | Some("svg") => Ok(()),
        Some(other) => Err(format!(
            "cannot plot to `{}`: plots are written as SVG, not `.{other}`; name the file `.svg`",
            path.display()
        )),
    }
}

/// Writes `groups` (each a list of output names drawn in one panel) to an SVG file.
pub fn write(result: &SimResult, groups: &[Vec<String>], title: &str, path: &Path) -> Result<(), String> {
    check_format(path)?;
    for name in groups.iter().flatten() {
        if result.column_index(name).is_none() {
            return Err(format!(
                "cannot plot `{name}`: it is not among the written variables (see --vars)"
            ));
        }
    }
    let mut svg = String::new();
    draw(result, groups, title, &mut svg)?;
    crate::files::write(path, svg.as_bytes()).map_err(|e| format!("cannot write `{}`: {e}", path.display()))
}

fn draw(result: &SimResult, groups: &[Vec<String>], title: &str, svg: &mut String) -> Result<(), String> {
    let height = 60 + 260 * groups.len() as u32;
    let root = SVGBackend::with_string(svg, (900, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(|e| e.to_string())?;
    let panels = root.split_evenly((groups.len().max(1), 1));
    let (t0, t1) = (
        result.time.first().copied().unwrap_or(0.0),
        result.time.last().copied().unwrap_or(1.0),
    );
    for (panel, group) in panels.iter().zip(groups) {
        let series: Vec<(String, Vec<(f64, f64)>)> = group
            .iter()
            .map(|name| {
                let values = result.column(name).unwrap_or_default();
                (name.clone(), result.time.iter().copied().zip(values).collect())
            })
            .collect();
        let (lo, hi) = series
            .iter()
            .flat_map(|(_, pts)| pts.iter().map(|p| p.1))
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        let pad = if hi > lo {
            0.05 * (hi - lo)
        } else {
            0.5 * lo.abs().max(1.0)
        };
        let unit = group
            .first()
            .and_then(|n| result.column_index(n))
            .map(|j| result.units[j].clone())
            .unwrap_or_default();
        let mut chart = ChartBuilder::on(panel)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(80)
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(format!("[{unit}]"))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, (name, pts)) in series.into_iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Writes a Bode diagram, `(f [Hz], gain [dB], phase [deg])` points, as SVG: the gain
/// above the phase, over a logarithmic frequency axis.
pub fn bode(points: &[(f64, f64, f64)], title: &str, path: &Path) -> Result<(), String> {
    check_format(path)?;
    let mut svg = String::new();
    draw_bode(points, title, &mut svg)?;
    crate::files::write(path, svg.as_bytes()).map_err(|e| format!("cannot write `{}`: {e}", path.display()))
}

fn draw_bode(points: &[(f64, f64, f64)], title: &str, svg: &mut String) -> Result<(), String> {
    let root = SVGBackend::with_string(svg, (900, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(|e| e.to_string())?;
    let panels = root.split_evenly((2, 1));
    let (f0, f1) = (points.first().map_or(1e-2, |p| p.0), points.last().map_or(1e2, |p| p.0));
    let panes: [(&str, fn(&(f64, f64, f64)) -> f64); 2] = [("gain [dB]", |p| p.1), ("phase [deg]", |p| p.2)];
    for (panel, (label, value)) in panels.iter().zip(panes) {
        let finite = || points.iter().map(value).filter(|v| v.is_finite());
        let lo = finite().fold(f64::INFINITY, f64::min);
        let hi = finite().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
        let mut chart = ChartBuilder::on(panel)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(80)
            .build_cartesian_2d((f0..f1).log_scale(), (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc(label)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        let line = points.iter().map(|p| (p.0, value(p))).filter(|p| p.1.is_finite());
        chart
            .draw_series(LineSeries::new(line, COLORS[0].stroke_width(2)))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}
