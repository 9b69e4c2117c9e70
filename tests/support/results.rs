//! What a scenario leaves behind: CSV traces and SVG/PNG plots under `results/hil/`, and
//! summary rows (scenario, thesis figure, quantity, thesis value, model prediction,
//! measured, tolerance and its reason, pass) — per scenario in `<scenario>.rows.json`, all
//! of them merged into `results/hil/summary.json` and printed as a table after each
//! scenario. `docs/validation.md` is generated from `summary.json` by the `validation-doc`
//! binary of this package.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sea_client::sweep::ResponsePoint;
use sea_model::tf::Complex;
use serde::{Deserialize, Serialize};

/// `results/hil/` of the repository (writable in the guest), or `SEA_HIL_RESULTS`.
pub fn results_dir() -> PathBuf {
    std::env::var_os("SEA_HIL_RESULTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("results")
                .join("hil")
        })
}

/// One checked quantity.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Row {
    /// The scenario (e.g. `s7_step`).
    pub scenario: String,
    /// The thesis figure or equation it reproduces.
    pub figure: String,
    /// What is compared, with its unit.
    pub quantity: String,
    /// What the thesis reports (text: the thesis gives some values only approximately).
    pub thesis: String,
    /// The model's prediction (sea-model through sea-config's `to_model`).
    pub model: f64,
    /// What the stack measured.
    pub measured: f64,
    /// The allowed |measured − model|.
    pub tolerance: f64,
    /// Why that tolerance.
    pub reason: String,
    /// |measured − model| ≤ tolerance.
    pub pass: bool,
    /// The plot files of the scenario, relative to `results/hil/`.
    pub plots: Vec<String>,
}

/// The results of one scenario, written by [`Results::finish`].
pub struct Results {
    scenario: String,
    dir: PathBuf,
    rows: Vec<Row>,
    plots: Vec<String>,
}

impl Results {
    /// Results of `scenario` into [`results_dir`].
    pub fn new(scenario: &str) -> Self {
        let dir = results_dir();
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        Self {
            scenario: scenario.to_owned(),
            dir,
            rows: Vec::new(),
            plots: Vec::new(),
        }
    }

    /// The path of `<scenario>_<stem>.<ext>` in the results directory.
    pub fn path(&self, stem: &str, ext: &str) -> PathBuf {
        self.dir.join(format!("{}_{stem}.{ext}", self.scenario))
    }

    /// Writes a CSV with `header` and one line per row.
    pub fn csv(&self, stem: &str, header: &[&str], rows: impl IntoIterator<Item = Vec<f64>>) {
        let mut s = header.join(",");
        s.push('\n');
        for r in rows {
            let line: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
            s.push_str(&line.join(","));
            s.push('\n');
        }
        let p = self.path(stem, "csv");
        std::fs::write(&p, s).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }

    /// Writes a time plot as SVG and PNG.
    pub fn time_plot(&mut self, stem: &str, plot: &sea_plot::TimePlot) {
        let p = self.path(stem, "svg");
        plot.write(p.with_extension(""))
            .unwrap_or_else(|e| panic!("plot {}: {e}", p.display()));
        self.plots.push(format!("{}_{stem}.png", self.scenario));
    }

    /// Writes a frequency plot as SVG and PNG.
    pub fn frequency_plot(&mut self, stem: &str, plot: &sea_plot::FrequencyPlot) {
        let p = self.path(stem, "svg");
        plot.write(p.with_extension(""))
            .unwrap_or_else(|e| panic!("plot {}: {e}", p.display()));
        self.plots.push(format!("{}_{stem}.png", self.scenario));
    }

    /// Writes a Bode plot as SVG and PNG.
    pub fn bode_plot(&mut self, stem: &str, plot: &sea_plot::BodePlot) {
        let p = self.path(stem, "svg");
        plot.write(p.with_extension(""))
            .unwrap_or_else(|e| panic!("plot {}: {e}", p.display()));
        self.plots.push(format!("{}_{stem}.png", self.scenario));
    }

    /// Records a comparison of `measured` with the model's `model` within `tolerance`
    /// (`reason` says why that much); returns whether it passed. All rows are asserted
    /// together by [`finish`](Self::finish), so one failure does not hide the others.
    #[allow(clippy::too_many_arguments)]
    pub fn check(
        &mut self,
        figure: &str,
        quantity: &str,
        thesis: &str,
        model: f64,
        measured: f64,
        tolerance: f64,
        reason: &str,
    ) -> bool {
        let pass = (measured - model).abs() <= tolerance;
        self.rows.push(Row {
            scenario: self.scenario.clone(),
            figure: figure.to_owned(),
            quantity: quantity.to_owned(),
            thesis: thesis.to_owned(),
            model,
            measured,
            tolerance,
            reason: reason.to_owned(),
            pass,
            plots: Vec::new(),
        });
        pass
    }

    /// Checks one measured point of F_l/F_d against the model's `model` at it: the magnitude
    /// within 3 % of the model plus 3 standard errors of the fit (`magnitude_reason` names
    /// what the 3 % covers: the emulator's integration against the model's exact ZOH, …),
    /// and the phase difference within 2° plus 3 standard errors (the relative standard
    /// error is the phase's in rad). `thesis` goes in the magnitude row.
    pub fn check_response(
        &mut self,
        figure: &str,
        name: &str,
        thesis: &str,
        model: Complex<f64>,
        r: &ResponsePoint,
        magnitude_reason: &str,
    ) {
        let sigma = r.relative_std_error;
        self.check(
            figure,
            &format!("{name}: |F_l/F_d| at {} Hz", r.freq_hz),
            thesis,
            model.norm(),
            r.magnitude(),
            0.03 * model.norm() + 3.0 * sigma * r.magnitude(),
            &format!("3 % ({magnitude_reason}) + 3 σ of the fit"),
        );
        let d = r.phase_deg - model.arg().to_degrees();
        self.check(
            figure,
            &format!("{name}: ∠F_l/F_d − model at {} Hz (deg)", r.freq_hz),
            "—",
            0.0,
            (d + 180.0).rem_euclid(360.0) - 180.0,
            2.0 + 3.0 * sigma.to_degrees(),
            "2° (integration) + 3 σ of the fit",
        );
    }

    /// Writes the rows (`<scenario>.rows.json`), merges every scenario's rows into
    /// `summary.json`, prints the whole table, and panics listing the rows that failed.
    pub fn finish(mut self) {
        for r in &mut self.rows {
            r.plots = self.plots.clone();
        }
        let p = self.dir.join(format!("{}.rows.json", self.scenario));
        std::fs::write(
            &p,
            serde_json::to_string_pretty(&self.rows).expect("rows to JSON"),
        )
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let all = merge(&self.dir);
        println!("{}", table(&all));
        let failed: Vec<String> = self
            .rows
            .iter()
            .filter(|r| !r.pass)
            .map(|r| {
                format!(
                    "{} ({}): measured {} vs model {} (tolerance {}: {})",
                    r.quantity, r.figure, r.measured, r.model, r.tolerance, r.reason
                )
            })
            .collect();
        assert!(
            failed.is_empty(),
            "{}: {} of {} checks failed:\n  {}",
            self.scenario,
            failed.len(),
            self.rows.len(),
            failed.join("\n  ")
        );
    }
}

/// Reads every `*.rows.json` of `dir`, writes `summary.json` (sorted by scenario) and
/// returns the rows.
pub fn merge(dir: &Path) -> Vec<Row> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.to_string_lossy().ends_with(".rows.json"))
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    let mut all = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap_or_default();
        let rows: Vec<Row> = serde_json::from_str(&text)
            .unwrap_or_else(|e| panic!("{}: not a rows file: {e}", f.display()));
        all.extend(rows);
    }
    let p = dir.join("summary.json");
    std::fs::write(&p, serde_json::to_string_pretty(&all).expect("to JSON"))
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    all
}

/// A number in 4 significant digits.
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..5).contains(&mag) {
        let decimals = (3 - mag).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// The rows as a plain-text table.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::from("sea-hil summary\n");
    let _ = writeln!(
        s,
        "{:<14} {:<12} {:<44} {:>12} {:>12} {:>12} {:>10} {:<4}",
        "scenario", "figure", "quantity", "thesis", "model", "measured", "tolerance", "pass"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<14} {:<12} {:<44} {:>12} {:>12} {:>12} {:>10} {:<4}",
            r.scenario,
            r.figure,
            r.quantity,
            r.thesis,
            num(r.model),
            num(r.measured),
            num(r.tolerance),
            if r.pass { "yes" } else { "NO" }
        );
    }
    s
}
