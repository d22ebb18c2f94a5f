//! The benchmarks behind `stretchcap bench`, whose figures go into `docs/`: each measures
//! and writes its Markdown table to the writer it is given (the binary gives stdout).

/// Writes one line of a bench's report to its writer, failing the bench if it cannot.
macro_rules! row {
    ($out:expr) => {
        writeln!($out)?
    };
    ($out:expr, $($t:tt)*) => {
        writeln!($out, $($t)*)?
    };
}

mod acq;
mod label;
mod live;
mod sim;
mod train;

pub use acq::run as acquisition;
pub use label::{deform, label};
pub use live::{Args as LiveArgs, run as live};
pub use sim::run as sim;
pub use train::{Args as TrainArgs, run as train};

use std::path::PathBuf;
use std::time::Instant;

use stretchcap_schemas::streams::{MocapFrame, MocapMarker};
use stretchcap_schemas::{Clock, FrameIndex, HostTimeNs, SystemClock};
use stretchcap_sessions::{Anchors, FlushPolicy, Session, StreamReader};
use stretchcap_workflows::Context;

fn mocap_frame(i: u64, markers: i32) -> MocapFrame {
    MocapFrame {
        frame: FrameIndex(i),
        mocap_time_s: i as f64 / 240.0,
        transmit_time_s: i as f64 / 240.0 + 0.003,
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

/// `bench store`: sustained write throughput of the session store for `rows` mocap rows of
/// `markers` markers, into `dir` (kept) or a temporary folder (removed after).
pub fn store(
    rows: u64,
    markers: i32,
    dir: Option<PathBuf>,
    out: &mut dyn std::io::Write,
) -> stretchcap_workflows::Result<()> {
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
    let arrow_mb = stats.bytes as f64 / 1e6;
    row!(
        out,
        "| rows | markers/row | flush policy | write rows/s | Arrow MB/s | fsyncs | segments | Parquet on disk | read rows/s |"
    );
    row!(out, "|---|---|---|---|---|---|---|---|---|");
    row!(
        out,
        "| {rows} | {markers} | {} rows / {} ms, segment {} rows | {:.0} | {:.1} | {} | {} | {:.1} MB | {:.0} |",
        policy.rows,
        policy.interval_ms,
        policy.segment_rows,
        rows as f64 / elapsed,
        arrow_mb / elapsed,
        stats.flushes,
        stats.segments,
        on_disk as f64 / 1e6,
        rows as f64 / read_elapsed,
    );
    row!(out, "(paper's mocap rate: 240 frames/s, so the store sustains {:.0}x it)", rows as f64 / elapsed / 240.0);
    if !keep {
        std::fs::remove_dir_all(&dir).ok();
    }
    Ok(())
}

/// `bench sensor`: the readout on each layout file, `rounds` noisy rounds of `sigma` pF.
pub fn sensor(
    layouts: &[String],
    sigma: f64,
    rounds: usize,
    seed: u64,
    out: &mut dyn std::io::Write,
) -> stretchcap_workflows::Result<()> {
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;
    use stretchcap_sensor::{CellSolver, Readout, physics};
    row!(
        out,
        "| layout | cells | rows M^I + M^II | cond(M^I) | cond(M) | RMS cell error M^I | RMS cell error M^I+M^II | solve µs/frame |"
    );
    row!(out, "|---|---|---|---|---|---|---|---|");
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
        row!(
            out,
            "| {} | {} | {} + {} | {:.1} | {:.2} | {:.4} pF | {:.4} pF | {:.1} |",
            layout.name,
            layout.cells.len(),
            full.rows_mandatory(),
            full.rows_extra(),
            conds[0],
            conds[1],
            rms[0],
            rms[1],
            timing * 1e6
        );
    }
    row!(
        out,
        "(σ = {sigma} pF per reading, {rounds} rounds per layout, seed {seed}; cells at 1–4x their rest capacitance)"
    );
    Ok(())
}
