//! What `demo` prints and writes: the accuracy table (MLP vs linear vs SVR), the live
//! path's latency, where everything went, as text, Markdown and a self-contained HTML page.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use stretchcap_learn::ErrorStats;
use stretchcap_schemas::streams::ReconstructionLatency;

use crate::quantile::quantile;

/// One model's line.
#[derive(Debug, serde::Serialize)]
pub struct ReportRow {
    /// `mlp`, `linear` or `svr`.
    pub model: String,
    /// Its errors on the test take.
    pub stats: ErrorStats,
    /// Fit time, s.
    pub fit_s: f64,
    /// Its error-over-time plot.
    pub plot: PathBuf,
    /// Its model directory.
    pub dir: PathBuf,
}

/// The live reconstruction's timing (cells in → mesh out), ms.
#[derive(Debug, Default, serde::Serialize)]
pub struct Latency {
    /// Rounds reconstructed.
    pub rounds: usize,
    /// Median.
    pub median_ms: f64,
    /// 90th percentile.
    pub p90_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
    /// Largest.
    pub max_ms: f64,
    /// Mean of the regressor's share.
    pub predict_ms: f64,
    /// Mean of the deformation's share.
    pub deform_ms: f64,
}

impl Latency {
    /// The summary of a session's `reconstruction_latency` rows.
    pub fn of(rows: &[ReconstructionLatency]) -> Latency {
        let ms = |ns: u64| ns as f64 * 1e-6;
        let mut total: Vec<f64> = rows.iter().map(|r| ms(r.latency_ns)).collect();
        total.sort_by(f64::total_cmp);
        let mean = |f: fn(&ReconstructionLatency) -> u64| {
            if rows.is_empty() { f64::NAN } else { rows.iter().map(|r| ms(f(r))).sum::<f64>() / rows.len() as f64 }
        };
        Latency {
            rounds: rows.len(),
            median_ms: quantile(&total, 0.5),
            p90_ms: quantile(&total, 0.9),
            p99_ms: quantile(&total, 0.99),
            max_ms: total.last().copied().unwrap_or(f64::NAN),
            predict_ms: mean(|r| r.predict_ns),
            deform_ms: mean(|r| r.deform_ns),
        }
    }
}

/// Everything the demo reports.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Training take, s.
    pub train_s: f64,
    /// Test take, s.
    pub test_s: f64,
    /// Training rows (labeled rounds).
    pub train_rows: usize,
    /// MLP hidden widths.
    pub hidden: String,
    /// One per model.
    pub rows: Vec<ReportRow>,
    /// Live latency of the test take.
    pub latency: Latency,
    /// Replayed meshes identical to the live ones, of how many.
    pub replay_identical: (usize, usize),
    /// The surface at the take's most deformed and worst-error rounds.
    pub surface: crate::demo_surface::SurfaceFigure,
    /// The MLP's per-marker error on the layout (SVG).
    #[serde(skip)]
    pub marker_map_svg: String,
    /// Every cell's capacitance over the test take (SVG).
    #[serde(skip)]
    pub cell_traces_svg: String,
    /// The demo's folder.
    pub out: PathBuf,
    /// Wall time of the whole demo, s.
    pub wall_s: f64,
}

impl Report {
    fn table(&self) -> String {
        let mut t = String::from("| model | mean (mm) | std (mm) | max (mm) | test frames | fit (s) |\n");
        t.push_str("|---|---:|---:|---:|---:|---:|\n");
        for r in &self.rows {
            let _ = writeln!(
                t,
                "| {} | {:.2} | {:.2} | {:.2} | {} | {:.0} |",
                r.model, r.stats.mean_mm, r.stats.std_mm, r.stats.max_mm, r.stats.frames, r.fit_s
            );
        }
        t
    }

    fn latency_line(&self) -> String {
        let l = &self.latency;
        format!(
            "live reconstruction ({} rounds): latency median {:.1} ms, p90 {:.1}, p99 {:.1}, max {:.1} (model {:.1} ms + deformation {:.1} ms on average)",
            l.rounds, l.median_ms, l.p90_ms, l.p99_ms, l.max_ms, l.predict_ms, l.deform_ms
        )
    }

    fn replay_line(&self) -> String {
        let (same, of) = self.replay_identical;
        format!("replay of the test take: {same} of {of} reconstructed meshes identical to the live ones, bit for bit")
    }

    /// The terminal summary.
    pub fn text(&self, train: &Path, test: &Path, models: &Path, html: &Path) -> String {
        let mut s = format!(
            "\n{} demo: {:.0} s training take ({} labeled rounds), {:.0} s test take, MLP {}; {:.0} s in all\n\n",
            self.scenario, self.train_s, self.train_rows, self.test_s, self.hidden, self.wall_s
        );
        s.push_str(&self.table());
        let _ = writeln!(s, "\n{}\n{}\n", self.latency_line(), self.replay_line());
        let _ = writeln!(s, "training session  {}", train.display());
        let _ = writeln!(s, "test session      {} (live reconstruction: reconstructed_meshes)", test.display());
        let _ = writeln!(s, "models            {}", models.display());
        let _ = writeln!(s, "plots             {}", self.out.join("plots").display());
        let _ = write!(s, "report            {}", html.display());
        s
    }

    /// The Markdown page (`accuracy.md`).
    pub fn markdown(&self) -> String {
        format!(
            "# stretchcap demo: {}\n\n{:.0} s training take ({} labeled rounds), {:.0} s test take, both recorded through the board emulator on a pty and the mocap emulator on UDP loopback. MLP hidden widths {}.\n\n{}\n{}\n\n{}\n",
            self.scenario,
            self.train_s,
            self.train_rows,
            self.test_s,
            self.hidden,
            self.table(),
            self.latency_line(),
            self.replay_line()
        )
    }

    /// The HTML report: the same, with the error plots inline.
    pub fn html(&self) -> String {
        let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
        let mut rows = String::new();
        for r in &self.rows {
            let _ = write!(
                rows,
                "<tr><td>{}</td><td>{:.2}</td><td>{:.2}</td><td>{:.2}</td><td>{}</td><td>{:.0}</td><td>{}</td></tr>",
                esc(&r.model),
                r.stats.mean_mm,
                r.stats.std_mm,
                r.stats.max_mm,
                r.stats.frames,
                r.fit_s,
                esc(&r.dir.display().to_string())
            );
        }
        let (deformed, worst) = (self.surface.most_deformed, self.surface.worst_error);
        let mut plots = format!(
            "<h2>The surface</h2><figure id=\"surface\">{}<figcaption>The MLP's live reconstruction of the test take at its most deformed round ({}) and at its worst-error round ({}, {:.2} mm mean marker error): triangles coloured by area against the rest mesh; dots are the mocap's labeled markers, rings the model's predictions, in the sensor's local frame.</figcaption></figure><h2>Where the error is</h2><figure id=\"marker-errors\">{}<figcaption>The MLP's mean error of each marker over the test take, at the marker's place on the flat sheet.</figcaption></figure><h2>The cells</h2><figure id=\"cell-traces\">{}<figcaption>Every cell's capacitance over the test take, relative to its first round: what the model reads.</figcaption></figure><h2>Marker error over time</h2>",
            self.surface.svg, deformed.0, worst.0, worst.1, self.marker_map_svg, self.cell_traces_svg
        );
        for r in &self.rows {
            let svg = std::fs::read_to_string(&r.plot).unwrap_or_default();
            let _ = write!(plots, "<figure>{svg}<figcaption>{}</figcaption></figure>", esc(&r.model));
        }
        format!(
            "<!doctype html><html><head><meta charset=\"utf-8\"><title>stretchcap demo: {scen}</title><style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:.3em .6em;text-align:right}}td:first-child{{text-align:left}}figure{{margin:1em 0}}figure svg{{max-width:100%;height:auto}}</style></head><body><h1>stretchcap demo: {scen}</h1><p>{train:.0} s training take ({rows_n} labeled rounds) and {test:.0} s test take, recorded through the board emulator on a pty and the mocap emulator on UDP loopback; MLP hidden widths {hidden}; {wall:.0} s in all.</p><table><tr><th>model</th><th>mean (mm)</th><th>std (mm)</th><th>max (mm)</th><th>test frames</th><th>fit (s)</th><th>model directory</th></tr>{rows}</table><p>{lat}</p><p>{rep}</p>{plots}</body></html>\n",
            scen = esc(&self.scenario),
            train = self.train_s,
            rows_n = self.train_rows,
            test = self.test_s,
            hidden = esc(&self.hidden),
            wall = self.wall_s,
            lat = esc(&self.latency_line()),
            rep = esc(&self.replay_line()),
        )
    }
}
