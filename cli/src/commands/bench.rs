//! `stretchcap bench ...`: benchmarks whose figures are written to docs/benchmarks.md.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use stretchcap_schemas::streams::{MocapFrame, MocapMarker};
use stretchcap_schemas::{Clock, FrameIndex, HostTimeNs, SystemClock};
use stretchcap_sessions::{Anchors, FlushPolicy, Session, StreamReader};

/// `bench` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum BenchCommand {
    /// Sustained write throughput of the session store for mocap-sized rows.
    Store {
        /// Rows to write.
        #[arg(long, default_value_t = 1_000_000)]
        rows: u64,
        /// Markers per mocap frame (the paper's sensors carry 21).
        #[arg(long, default_value_t = 21)]
        markers: i32,
        /// Where to write the session (default: a fresh folder under the temp dir, removed after).
        #[arg(long)]
        dir: Option<PathBuf>,
    },
    /// The readout on each layout: noise RMS with M^I alone and with M^II, solve time per frame.
    Sensor {
        /// Layout files.
        #[arg(default_values_t = ["config/sensors/paper-3x2.toml".to_string(), "config/sensors/prototype-92.toml".to_string(), "config/sensors/biceps-144.toml".to_string()])]
        layouts: Vec<String>,
        /// Measurement noise, pF (standard deviation per combination reading).
        #[arg(long, default_value_t = 0.05)]
        sigma_pf: f64,
        /// Noisy rounds per layout.
        #[arg(long, default_value_t = 2000)]
        rounds: usize,
        /// RNG seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// The highest rate the acquisition graph records with zero loss (a simulated take
    /// replayed at full speed through board, mocap-ingest, synchronizer and recorders).
    Acquisition {
        /// The scenario.
        #[arg(long, default_value = "elbow")]
        scenario: String,
        /// Simulated seconds.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
    },
    /// Simulated seconds per wall second for each scenario, bare and recorded to a session.
    Sim {
        /// Scenarios (default: every shipped one).
        scenarios: Vec<String>,
        /// Simulated seconds per scenario.
        #[arg(long, default_value_t = 30.0)]
        seconds: f64,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Labeling a simulated take (21 markers; dropouts raised until it has the tracks asked
    /// for), against the simulator's truth.
    Label {
        /// The scenario.
        #[arg(long, default_value = "elbow")]
        scenario: String,
        /// Mocap frames.
        #[arg(long, default_value_t = 17_000)]
        frames: usize,
        /// Marker dropouts per marker per minute (the shipped elbow has 4).
        #[arg(long, default_value_t = 14.0)]
        dropouts_per_min: f64,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// List every piece labeled differently from the truth (on stderr).
        #[arg(long)]
        verbose: bool,
    },
    /// The paper-size MLP: a training step (and its optimizer share), an epoch of 8,800
    /// rows, batch-1 inference latency.
    Train(crate::commands::bench_train::Args),
    /// The live path (model → mesh) per model size against the memory-bandwidth floor.
    Live(crate::commands::bench_live::Args),
    /// One deformation of the bent elbow's mesh from its 21 marker vertices, per method:
    /// set-up, a solve, a new constraint set, and the error from the simulator's skin.
    Deform {
        /// The scenario.
        #[arg(long, default_value = "elbow")]
        scenario: String,
        /// Local–global iterations per solve.
        #[arg(long, default_value_t = 10)]
        iterations: usize,
    },
}

/// Runs a `bench` subcommand.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Store { rows, markers, dir } => store(rows, markers, dir),
        BenchCommand::Sensor { layouts, sigma_pf, rounds, seed } => sensor(&layouts, sigma_pf, rounds, seed),
        BenchCommand::Acquisition { scenario, seconds } => crate::commands::bench_acq::run(&scenario, seconds),
        BenchCommand::Sim { scenarios, seconds, seed } => crate::commands::bench_sim::run(&scenarios, seconds, seed),
        BenchCommand::Label { scenario, frames, dropouts_per_min, seed, verbose } => {
            crate::commands::bench_label::label(&scenario, frames, dropouts_per_min, seed, verbose)
        }
        BenchCommand::Train(a) => crate::commands::bench_train::run(a),
        BenchCommand::Live(a) => crate::commands::bench_live::run(a),
        BenchCommand::Deform { scenario, iterations } => crate::commands::bench_label::deform(&scenario, iterations),
    }
}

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

fn store(rows: u64, markers: i32, dir: Option<PathBuf>) -> anyhow::Result<()> {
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
    anyhow::ensure!(read_back as u64 == rows, "read back {read_back} rows of {rows}");
    let arrow_mb = stats.bytes as f64 / 1e6;
    println!(
        "| rows | markers/row | flush policy | write rows/s | Arrow MB/s | fsyncs | segments | Parquet on disk | read rows/s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    println!(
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
    println!("(paper's mocap rate: 240 frames/s, so the store sustains {:.0}x it)", rows as f64 / elapsed / 240.0);
    if !keep {
        std::fs::remove_dir_all(&dir).ok();
    }
    Ok(())
}

fn sensor(layouts: &[String], sigma: f64, rounds: usize, seed: u64) -> anyhow::Result<()> {
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;
    use stretchcap_sensor::{CellSolver, Readout, physics};
    println!(
        "| layout | cells | rows M^I + M^II | cond(M^I) | cond(M) | RMS cell error M^I | RMS cell error M^I+M^II | solve µs/frame |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for file in layouts {
        let layout = super::layout::load(std::path::Path::new(file))?;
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
        println!(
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
    println!(
        "(σ = {sigma} pF per reading, {rounds} rounds per layout, seed {seed}; cells at 1–4x their rest capacitance)"
    );
    Ok(())
}
