//! The outcome of a study: one row per parameter set (the start and each loop's
//! result) with every criterion, as CSV and Markdown, and the step responses of all
//! rows overlaid in one SVG.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::criteria::Step;
use crate::run::write_atomic;
use crate::zn::Ultimate;
use crate::{Error, Study};

/// One parameter set and how it performs.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    pub name: String,
    pub parameters: Vec<f64>,
    /// In the order of the study's criteria.
    pub criteria: Vec<f64>,
    pub stable: bool,
    /// `ln F` of the loop that produced it, against that loop's reference.
    pub ln_cost: Option<f64>,
    pub evaluations: usize,
    pub failures: usize,
    /// False for the best so far of an interrupted loop.
    pub complete: bool,
    pub time: Vec<f64>,
    pub output: Vec<f64>,
    pub unit: String,
}

#[derive(Clone, Debug, Default)]
pub struct Report {
    pub parameter_names: Vec<String>,
    pub criteria_names: Vec<String>,
    pub output_name: String,
    pub step: Option<Step>,
    pub ultimate: Option<Ultimate>,
    pub stages: Vec<Stage>,
    pub interrupted: bool,
    pub resumed: bool,
    /// Simulations run by this invocation (Ziegler–Nichols, PSO and table rows).
    pub simulations: usize,
    pub seconds: f64,
    pub files: Vec<PathBuf>,
}

/// Six significant digits, without trailing zeros; exponent form far from 1.
fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    if !(-3..6).contains(&magnitude) {
        return format!("{x:.5e}");
    }
    let decimals = (5 - magnitude).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

impl Stage {
    fn status(&self) -> &'static str {
        match (self.complete, self.stable) {
            (false, _) => "interrupted",
            (true, false) => "unstable",
            (true, true) => "ok",
        }
    }
}

impl Report {
    pub fn new(study: &Study) -> Report {
        Report {
            parameter_names: study.parameters.iter().map(|p| p.name.clone()).collect(),
            criteria_names: study.criteria.list.iter().map(|c| c.name.clone()).collect(),
            output_name: study.criteria.signals.output.clone(),
            step: Some(study.criteria.step),
            ..Report::default()
        }
    }

    fn header(&self) -> Vec<String> {
        let mut h = vec!["stage".to_string()];
        h.extend(self.parameter_names.iter().cloned());
        h.extend(self.criteria_names.iter().cloned());
        h.extend(["ln_cost", "evaluations", "failed", "status"].map(String::from));
        h
    }

    /// Full precision, one row per stage.
    pub fn csv(&self) -> String {
        let mut out = self.header().iter().map(|h| csv_field(h)).collect::<Vec<_>>().join(",") + "\n";
        for s in &self.stages {
            let mut row = vec![csv_field(&s.name)];
            row.extend(s.parameters.iter().chain(&s.criteria).map(|v| v.to_string()));
            row.push(s.ln_cost.map(|c| c.to_string()).unwrap_or_default());
            row.extend([
                s.evaluations.to_string(),
                s.failures.to_string(),
                s.status().to_string(),
            ]);
            out += &(row.join(",") + "\n");
        }
        out
    }

    pub fn markdown(&self) -> String {
        let mut out = String::new();
        if let Some(u) = &self.ultimate {
            out += &format!(
                "Ziegler–Nichols: Ku = {}, Tu = {} s ({} simulations)\n\n",
                short(u.ku),
                short(u.tu),
                u.simulations
            );
        }
        let header = self.header();
        out += &format!("| {} |\n", header.join(" | "));
        out += &format!("|{}\n", "---|".repeat(header.len()));
        for s in &self.stages {
            let mut row = vec![s.name.clone()];
            row.extend(s.parameters.iter().chain(&s.criteria).map(|&v| short(v)));
            row.push(s.ln_cost.map(short).unwrap_or_default());
            row.extend([
                s.evaluations.to_string(),
                s.failures.to_string(),
                s.status().to_string(),
            ]);
            out += &format!("| {} |\n", row.join(" | "));
        }
        out
    }

    /// The step responses of every stage and the setpoint, as SVG text.
    pub fn svg(&self) -> Result<String, String> {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (960, 560)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            let samples = || self.stages.iter().flat_map(|s| s.time.iter().zip(&s.output));
            let (mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY);
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (&t, &y) in samples().filter(|(_, y)| y.is_finite()) {
                (t0, t1, lo, hi) = (t0.min(t), t1.max(t), lo.min(y), hi.max(y));
            }
            if let Some(step) = self.step {
                (lo, hi) = (lo.min(step.from.min(step.to)), hi.max(step.from.max(step.to)));
            }
            if t1 <= t0 || hi < lo {
                return Err("no samples to plot".into());
            }
            let pad = 0.05 * (hi - lo).max(1e-12);
            let unit = self
                .stages
                .first()
                .map(|s| s.unit.as_str())
                .filter(|u| !u.is_empty() && *u != "1");
            let y_label = unit.map_or(self.output_name.clone(), |u| format!("{} [{u}]", self.output_name));
            let mut chart = ChartBuilder::on(&root)
                .caption("Step responses", ("sans-serif", 22))
                .margin(16)
                .x_label_area_size(44)
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(y_label)
                .draw()
                .map_err(|e| e.to_string())?;
            if let Some(step) = self.step {
                let setpoint = [
                    (t0, step.setpoint(t0)),
                    (step.time.max(t0), step.from),
                    (step.time.max(t0), step.to),
                    (t1, step.to),
                ];
                let grey = BLACK.mix(0.5);
                chart
                    .draw_series(LineSeries::new(setpoint, grey.stroke_width(1)))
                    .map_err(|e| e.to_string())?
                    .label("setpoint")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
            }
            for (i, s) in self.stages.iter().enumerate() {
                let color = Palette99::pick(i).to_rgba();
                let points = s
                    .time
                    .iter()
                    .zip(&s.output)
                    .filter(|(_, y)| y.is_finite())
                    .map(|(&t, &y)| (t, y));
                chart
                    .draw_series(LineSeries::new(points, color.stroke_width(2)))
                    .map_err(|e| e.to_string())?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::LowerRight)
                .draw()
                .map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())?;
        }
        Ok(text)
    }

    /// Writes `results.csv`, `results.md` and `step-responses.svg` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, Error> {
        let csv = dir.join("results.csv");
        write_atomic(&csv, self.csv().as_bytes())?;
        let md = dir.join("results.md");
        write_atomic(&md, self.markdown().as_bytes())?;
        let svg = dir.join("step-responses.svg");
        let text = self.svg().map_err(|message| Error::Plot {
            path: svg.clone(),
            message,
        })?;
        write_atomic(&svg, text.as_bytes())?;
        Ok(vec![csv, md, svg])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_numbers() {
        assert_eq!(short(1.8), "1.8");
        assert_eq!(short(13_800.0), "13800");
        assert_eq!(short(7.246e-4), "7.24600e-4");
        assert_eq!(short(0.806115288), "0.806115");
        assert_eq!(short(2.0e7), "2.00000e7");
        assert_eq!(short(0.0), "0");
    }

    fn report() -> Report {
        let stage = |name: &str, k: f64| Stage {
            name: name.into(),
            parameters: vec![k, 2.0 * k],
            criteria: vec![0.5 * k],
            stable: true,
            ln_cost: Some(-k),
            evaluations: 10,
            failures: 1,
            complete: true,
            time: vec![0.0, 1.0, 2.0],
            output: vec![0.0, k, 1.0],
            unit: "m".into(),
        };
        Report {
            parameter_names: vec!["Kp".into(), "Ki".into()],
            criteria_names: vec!["itse".into()],
            output_name: "y".into(),
            step: Some(Step {
                time: 0.5,
                from: 0.0,
                to: 1.0,
            }),
            stages: vec![stage("a, b", 1.0), stage("c", 1.5)],
            ..Report::default()
        }
    }

    #[test]
    fn tables() {
        let r = report();
        assert_eq!(r.csv(), "stage,Kp,Ki,itse,ln_cost,evaluations,failed,status\n\"a, b\",1,2,0.5,-1,10,1,ok\nc,1.5,3,0.75,-1.5,10,1,ok\n");
        let md = r.markdown();
        assert!(
            md.starts_with("| stage | Kp | Ki | itse | ln_cost | evaluations | failed | status |\n|---|---|"),
            "{md}"
        );
        assert!(md.contains("| c | 1.5 | 3 | 0.75 | -1.5 | 10 | 1 | ok |"), "{md}");
    }

    #[test]
    fn plot_has_a_line_per_stage_and_the_setpoint() {
        let svg = report().svg().unwrap_or_else(|e| panic!("{e}"));
        assert!(
            svg.starts_with("<svg")
                && svg.contains("Step responses")
                && svg.contains("setpoint")
                && svg.contains("a, b")
        );
        // Each stage in its colour, twice: the curve and its legend mark.
        assert_eq!(svg.matches("stroke=\"#E6194B\" stroke-width=\"2\"").count(), 2);
        assert_eq!(svg.matches("stroke=\"#3CB44B\" stroke-width=\"2\"").count(), 2);
        assert_eq!(svg.matches("opacity=\"0.5\"").count(), 2, "the setpoint and its mark");
    }
}
