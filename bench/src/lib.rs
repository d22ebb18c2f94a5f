//! The benchmarks behind `stretchcap bench`, whose figures go into `docs/`: each measures
//! and returns its figures as a typed value, which serializes as the bench's `--json` and
//! writes itself as the Markdown table of `docs/benchmarks.md` ([`Table`]).

/// Writes one line of a bench's table to its writer.
macro_rules! row {
    ($out:expr) => {
        writeln!($out)?
    };
    ($out:expr, $($t:tt)*) => {
        writeln!($out, $($t)*)?
    };
}

mod acq;
mod acq_rig;
mod label;
mod live;
mod sessions;
mod sim;
mod train;

pub use acq::{AcquisitionFigures, Rig, run as acquisition};
pub use label::{DeformFigures, DeformMethod, LabelFigures, deform, label};
pub use live::{Args as LiveArgs, LiveFigures, LiveModel, TotalMs, run as live};
pub use sessions::{SessionsFigures, run as sessions};
pub use sim::{SimFigures, SimScenario, run as sim};
pub use train::{Args as TrainArgs, TrainFigures, run as train};

use serde::Serialize;

/// A bench's figures as the Markdown table (and notes) that `docs/benchmarks.md` shows.
pub trait Table {
    /// Writes the table.
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()>;
}

/// The process's peak resident memory so far, MB (`VmHWM` of `/proc/self/status`; `None`
/// where there is no such file).
pub fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0 / 1e6)
}

/// What `bench ... --json` prints: the bench's figures and the process's peak resident
/// memory at its end.
#[derive(Debug, Serialize)]
pub struct Reported<T> {
    /// The bench's name (`store`, `live`, ...).
    pub bench: &'static str,
    /// Peak resident memory of the process, MB.
    pub peak_rss_mb: Option<f64>,
    /// The figures.
    #[serde(flatten)]
    pub figures: T,
}

use std::path::PathBuf;
use std::time::Instant;

use stretchcap_schemas::streams::{MocapFrame, MocapMarker};
use stretchcap_schemas::{Clock, FrameIndex, HostTimeNs, SystemClock};
use stretchcap_sessions::{Anchors, FlushPolicy, Session, StreamReader};
use stretchcap_workflows::Context;

fn mocap_frame(i: u64, markers: i32) -> MocapFrame {
    MocapFrame {
        frame: FrameIndex(i),
        mocap_time_s: i as f64 / PAPER_MOCAP_HZ,
        transmit_time_s: i as f64 / PAPER_MOCAP_HZ + 0.003,
        host_time_ns: HostTimeNs(i * 4_166_667),
        markers: (0..markers)
            .map(|m| MocapMarker {
                track_id: m + 1000 * (i / 5000) as i32,
                x_mm: (i as f32 * 0.01).sin() * 100.0 + m as f32,
                y_mm: (i as f32 * 0.013).cos() * 80.0,
                z_mm: 1200.0 + m as f32 * 3.0,
                residual_mm: 0.2,
                labeled: true,
            })
            .collect(),
    }
}

fn dir_size(dir: &std::path::Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    entries
        .flatten()
        .map(|e| {
            let p = e.path();
            if p.is_dir() { dir_size(&p) } else { e.metadata().map_or(0, |m| m.len()) }
        })
        .sum()
}

/// The mocap rate the paper's figures imply (17,000 frames in 3 minutes, an OptiTrack
/// camera's 100 Hz; `docs/simulator.md`, "Rates and sizes against the paper").
pub const PAPER_MOCAP_HZ: f64 = 100.0;

/// `bench store`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct StoreFigures {
    /// Rows written.
    pub rows: u64,
    /// Markers per row.
    pub markers: i32,
    /// The flush policy: rows per flush.
    pub flush_rows: usize,
    /// The flush policy: the longest time between flushes, ms.
    pub flush_interval_ms: u64,
    /// The flush policy: rows per Parquet segment.
    pub segment_rows: u64,
    /// Rows written per second.
    pub write_rows_per_s: f64,
    /// Arrow IPC written per second, MB/s.
    pub write_arrow_mb_per_s: f64,
    /// fsyncs of the write-ahead log.
    pub fsyncs: u64,
    /// Parquet segments written.
    pub segments: u64,
    /// The session's size on disk, MB.
    pub on_disk_mb: f64,
    /// Rows read back per second.
    pub read_rows_per_s: f64,
    /// Write rate over the paper's mocap stream (100 Hz: 17,000 frames in 3 minutes).
    pub x_mocap_100_hz: f64,
}

/// `bench store`: sustained write throughput of the session store for `rows` mocap rows of
/// `markers` markers, into `dir` (kept) or a temporary folder (removed after).
pub fn store(rows: u64, markers: i32, dir: Option<PathBuf>) -> stretchcap_workflows::Result<StoreFigures> {
    let keep = dir.is_some();
    let dir =
        dir.unwrap_or_else(|| std::env::temp_dir().join(format!("stretchcap-bench-store-{}", std::process::id())));
    let clock = SystemClock::new();
    let policy = FlushPolicy::default();
    let anchors = Anchors { wall_origin_ns: clock.origin_wall().0, monotonic_start_ns: clock.now().0 };
    let session = Session::create(&dir, serde_json::json!({"bench": "store"}), anchors, policy)
        .with_context(|| format!("creating {}", dir.display()))?;
    let frames: Vec<MocapFrame> = (0..1000).map(|i| mocap_frame(i, markers)).collect();
    let mut writer = session.writer::<MocapFrame>()?;
    let start = Instant::now();
    for i in 0..rows {
        let mut f = frames[(i % 1000) as usize].clone();
        f.frame = FrameIndex(i);
        writer.append(f, clock.now())?;
    }
    let stats = writer.close()?;
    let elapsed = start.elapsed().as_secs_f64();
    session.close(serde_json::json!({"clean": true}))?;
    drop(session);
    let on_disk = dir_size(&dir);
    let read_start = Instant::now();
    let read_back: usize =
        StreamReader::<MocapFrame>::open(&dir)?.map(|b| b.map(|v| v.len())).sum::<Result<usize, _>>()?;
    let read_elapsed = read_start.elapsed().as_secs_f64();
    stretchcap_workflows::ensure!(read_back as u64 == rows, "read back {read_back} rows of {rows}");
    if !keep {
        std::fs::remove_dir_all(&dir).ok();
    }
    Ok(StoreFigures {
        rows,
        markers,
        flush_rows: policy.rows,
        flush_interval_ms: policy.interval_ms,
        segment_rows: policy.segment_rows,
        write_rows_per_s: rows as f64 / elapsed,
        write_arrow_mb_per_s: stats.bytes as f64 / 1e6 / elapsed,
        fsyncs: stats.flushes,
        segments: stats.segments,
        on_disk_mb: on_disk as f64 / 1e6,
        read_rows_per_s: rows as f64 / read_elapsed,
        x_mocap_100_hz: rows as f64 / elapsed / PAPER_MOCAP_HZ,
    })
}

impl Table for StoreFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(
            out,
            "| rows | markers/row | flush policy | write rows/s | Arrow MB/s | fsyncs | segments | Parquet on disk | read rows/s |"
        );
        row!(out, "|---|---|---|---|---|---|---|---|---|");
        row!(
            out,
            "| {} | {} | {} rows / {} ms, segment {} rows | {:.0} | {:.1} | {} | {} | {:.1} MB | {:.0} |",
            self.rows,
            self.markers,
            self.flush_rows,
            self.flush_interval_ms,
            self.segment_rows,
            self.write_rows_per_s,
            self.write_arrow_mb_per_s,
            self.fsyncs,
            self.segments,
            self.on_disk_mb,
            self.read_rows_per_s,
        );
        row!(
            out,
            "(the paper's mocap rate: about 100 frames/s, 17,000 in 3 minutes, so the store sustains {:.0}x it)",
            self.x_mocap_100_hz
        );
        Ok(())
    }
}

/// `bench sensor`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct SensorFigures {
    /// Measurement noise per combination reading, pF.
    pub sigma_pf: f64,
    /// Noisy rounds per layout.
    pub rounds: usize,
    /// RNG seed.
    pub seed: u64,
    /// One row per layout.
    pub layouts: Vec<SensorLayout>,
}

/// One layout of `bench sensor`.
#[derive(Debug, Clone, Serialize)]
pub struct SensorLayout {
    /// The layout's name.
    pub layout: String,
    /// Cells.
    pub cells: usize,
    /// Rows of M^I.
    pub rows_mandatory: usize,
    /// Rows of M^II.
    pub rows_extra: usize,
    /// Condition number of M^I.
    pub cond_mandatory: f64,
    /// Condition number of M^I + M^II.
    pub cond_full: f64,
    /// RMS cell error with M^I alone, pF.
    pub rms_mandatory_pf: f64,
    /// RMS cell error with M^I + M^II, pF.
    pub rms_full_pf: f64,
    /// Solve time per frame (M^I + M^II), µs.
    pub solve_us: f64,
}

/// `bench sensor`: the readout on each layout file, `rounds` noisy rounds of `sigma` pF.
pub fn sensor(layouts: &[String], sigma: f64, rounds: usize, seed: u64) -> stretchcap_workflows::Result<SensorFigures> {
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;
    use stretchcap_sensor::{CellSolver, Readout, physics};
    let mut rows = Vec::new();
    for file in layouts {
        let layout = {
            let text = std::fs::read_to_string(file).with_context(|| format!("reading {file}"))?;
            stretchcap_sensor::Layout::from_toml(&text, file)?
        };
        let full = Readout::for_layout(&layout);
        let mandatory = full.mandatory_only();
        // Rest capacitances of the cells (ε_r = 2.8, 200 µm dielectric), stretched by up to 2x.
        let rest: Vec<f64> = layout.cells.iter().map(|c| physics::plate_capacitance_pf(c.area_mm2, 2.8, 0.2)).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut rms = Vec::new();
        let mut conds = Vec::new();
        let mut timing = 0.0;
        for readout in [&mandatory, &full] {
            let solver = CellSolver::new(readout)?;
            conds.push(solver.condition());
            let mut sum = 0.0;
            let mut solve_s = 0.0;
            for _ in 0..rounds {
                let truth: Vec<f64> = rest.iter().map(|c| c * rng.random_range(1.0..4.0)).collect();
                let noisy: Vec<f64> =
                    readout.measure(&truth).iter().map(|m| m + sigma * rng.sample::<f64, _>(StandardNormal)).collect();
                let start = Instant::now();
                let got = solver.solve(&noisy)?;
                solve_s += start.elapsed().as_secs_f64();
                sum += got.iter().zip(&truth).map(|(g, t)| (g - t).powi(2)).sum::<f64>();
            }
            rms.push((sum / (rounds * layout.cells.len()) as f64).sqrt());
            timing = solve_s / rounds as f64;
        }
        rows.push(SensorLayout {
            layout: layout.name.clone(),
            cells: layout.cells.len(),
            rows_mandatory: full.rows_mandatory(),
            rows_extra: full.rows_extra(),
            cond_mandatory: conds[0],
            cond_full: conds[1],
            rms_mandatory_pf: rms[0],
            rms_full_pf: rms[1],
            solve_us: timing * 1e6,
        });
    }
    Ok(SensorFigures { sigma_pf: sigma, rounds, seed, layouts: rows })
}

impl Table for SensorFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(
            out,
            "| layout | cells | rows M^I + M^II | cond(M^I) | cond(M) | RMS cell error M^I | RMS cell error M^I+M^II | solve µs/frame |"
        );
        row!(out, "|---|---|---|---|---|---|---|---|");
        for r in &self.layouts {
            row!(
                out,
                "| {} | {} | {} + {} | {:.1} | {:.2} | {:.4} pF | {:.4} pF | {:.1} |",
                r.layout,
                r.cells,
                r.rows_mandatory,
                r.rows_extra,
                r.cond_mandatory,
                r.cond_full,
                r.rms_mandatory_pf,
                r.rms_full_pf,
                r.solve_us
            );
        }
        row!(
            out,
            "(σ = {} pF per reading, {} rounds per layout, seed {}; cells at 1–4x their rest capacitance)",
            self.sigma_pf,
            self.rounds,
            self.seed
        );
        Ok(())
    }
}
