//! `stretchcap bench live`: the live path (cells in → markers → dense mesh) for the 92-cell
//! layout, per model size, against this machine's memory-bandwidth floor: batch-1 inference
//! reads every weight once per frame, so `weight bytes / read bandwidth` is the least time a
//! frame's prediction can take.

use std::sync::Arc;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use stretchcap_emulators::shipped::load_scenario;
use stretchcap_learn::{Dataset, LinearRegression, MlpConfig, MlpTrainer, Precision, Regressor};
use stretchcap_reconstruct::{ReconstructParams, Reconstructor};
use stretchcap_stages::label_take::marker_model;

use serde::Serialize;
use stretchcap_workflows::quantile::quantile;

use crate::Table;

/// `bench live`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct LiveFigures {
    /// The layout's name.
    pub layout: String,
    /// Cells.
    pub cells: usize,
    /// Markers.
    pub markers: usize,
    /// Vertices of the mesh deformed.
    pub mesh_vertices: usize,
    /// Threads of the pool.
    pub threads: usize,
    /// Read bandwidth from DRAM (512 MB), one thread, GB/s.
    pub read_gb_s_dram_one_thread: f64,
    /// Read bandwidth from DRAM, every thread, GB/s.
    pub read_gb_s_dram: f64,
    /// Read bandwidth of a 43 MB buffer read again and again, one thread, GB/s.
    pub read_gb_s_cached_one_thread: f64,
    /// Read bandwidth of that buffer, every thread, GB/s.
    pub read_gb_s_cached: f64,
    /// Frames timed per model.
    pub frames: usize,
    /// Idle time before each frame, ms (0: back to back).
    pub idle_ms: f64,
    /// One row per model.
    pub models: Vec<LiveModel>,
}

/// One model of `bench live`.
#[derive(Debug, Clone, Serialize)]
pub struct LiveModel {
    /// `MLP 2048,...` or `linear`.
    pub name: String,
    /// Hidden widths (empty for the linear model).
    pub hidden: Vec<usize>,
    /// The precision it predicts in (`f32`, `q8`).
    pub precision: Precision,
    /// Weights as the prediction reads them, MB.
    pub weights_mb: f64,
    /// The least time a prediction can take, reading every weight once from DRAM, ms.
    pub floor_dram_ms: f64,
    /// The same from the cached buffer's bandwidth, ms.
    pub floor_cache_ms: f64,
    /// Prediction, median, ms.
    pub predict_ms_median: f64,
    /// The median prediction over the DRAM floor.
    pub predict_over_floor: f64,
    /// The mesh's deformation, median, ms.
    pub deform_ms_median: f64,
    /// Prediction + deformation, ms.
    pub total_ms: TotalMs,
    /// The largest distance of a vertex of the live (f32-blended) mesh from the same
    /// transforms blended in f64, over [`MESH_CHECKS`] frames after the timed ones, mm.
    pub mesh_f32_max_mm: f64,
}

/// Quantiles of a frame's total time, ms.
#[derive(Debug, Clone, Serialize)]
pub struct TotalMs {
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// The slowest frame.
    pub max: f64,
}

/// Arguments of `bench live`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct Args {
    /// The scenario whose sensor is used (its layout and marker set).
    #[cfg_attr(feature = "clap", arg(long, default_value = "elbow"))]
    scenario: String,
    /// Frames timed per model.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 300))]
    frames: usize,
    /// MLP sizes to time, as hidden widths separated by `/` (the paper's first).
    #[cfg_attr(feature = "clap", arg(long, default_value = "2048,2048,2048,1024/512,512,512,256/256,256,256,128"))]
    sizes: String,
    /// The precisions each MLP is timed in.
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', default_value = "f32,q8"))]
    precisions: Vec<Precision>,
    /// Idle time before each frame, ms: 0 times the frames back to back; the board's
    /// ~125 ms between rounds shows what a live round pays after the machine idled.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    idle_ms: f64,
}

/// Frames whose mesh is checked against the f64 blend.
const MESH_CHECKS: usize = 30;

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Read bandwidth, GB/s, of a buffer of `bytes`: the best of a few integer sums (which the
/// compiler vectorizes, so the loads, not the adds, set the pace), on one thread and on all.
fn read_bandwidth(bytes: usize) -> (f64, f64) {
    let data: Vec<u64> = (0..bytes / 8).map(|i| i as u64).collect();
    let gb = (data.len() * 8) as f64 / 1e9;
    let sum = |c: &[u64]| c.iter().fold(0u64, |a, &b| a.wrapping_add(b));
    let mut best = (0.0f64, 0.0f64);
    for _ in 0..6 {
        let t = Instant::now();
        std::hint::black_box(sum(&data));
        best.0 = best.0.max(gb / t.elapsed().as_secs_f64());
        let t = Instant::now();
        let s = data.par_chunks(1 << 15).map(sum).reduce(|| 0, u64::wrapping_add);
        std::hint::black_box(s);
        best.1 = best.1.max(gb / t.elapsed().as_secs_f64());
    }
    best
}

/// A synthetic set of the sensor's size (the timing does not depend on what was learned).
fn synthetic(cells: usize, markers: usize, rows: usize) -> stretchcap_workflows::Result<Dataset> {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut d = Dataset::new(cells, markers);
    for r in 0..rows {
        let c: Vec<f32> = (0..cells).map(|_| rng.random_range(20.0..40.0)).collect();
        let m: Vec<[f32; 3]> =
            (0..markers).map(|k| [c[k % cells], c[(k + 3) % cells], 0.5 * c[(k + 7) % cells]]).collect();
        d.push(0, r as u64, &c, &m, &vec![true; markers])?;
    }
    Ok(d)
}

/// The bytes a prediction reads: the quantized blocks, or every parameter as f32.
fn weight_bytes(regressor: &Regressor, cells: usize, outputs: usize) -> usize {
    match regressor {
        Regressor::Mlp(m) => match &m.quantized {
            Some(q) => q.weight_bytes(),
            None => m.net.config().parameters(cells, outputs) * 4,
        },
        _ => (cells + 1) * outputs * 4,
    }
}

/// Runs `bench live`.
pub fn run(a: Args) -> stretchcap_workflows::Result<LiveFigures> {
    let idle = std::time::Duration::try_from_secs_f64(a.idle_ms / 1e3).map_err(|_| {
        stretchcap_workflows::Error::msg(format!("--idle-ms {}: not a time of 0 ms or more", a.idle_ms))
    })?;
    let loaded = load_scenario(&a.scenario, None)?;
    let model = marker_model(&loaded.layout, None)?;
    let (cells, markers) = (loaded.layout.cells.len(), model.marker_vertices.len());
    let (one, all) = read_bandwidth(512 << 20);
    let (cached_one, cached_all) = read_bandwidth(43 << 20);
    let data = synthetic(cells, markers, 600)?;
    let (train, validation) = data.split_by_time(0.2)?;
    let mut models: Vec<(String, Vec<usize>, Regressor)> = Vec::new();
    for size in a.sizes.split('/').filter(|s| !s.is_empty()) {
        let hidden: Vec<usize> = size.split(',').map(str::parse).collect::<Result<_, _>>()?;
        let config = MlpConfig { hidden: hidden.clone(), max_epochs: 1, ..MlpConfig::default() };
        let mut trainer = MlpTrainer::new(&train, &validation, config)?;
        trainer.run_epoch()?;
        models.push((format!("MLP {size}"), hidden, Regressor::Mlp(trainer.finish()?)));
    }
    let linear = Regressor::Linear(LinearRegression::fit(&train, 0.0)?);
    models.push(("linear".into(), Vec::new(), linear));
    let mut rows = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for (name, hidden, mut regressor) in models {
        let precisions = if hidden.is_empty() { vec![Precision::F32] } else { a.precisions.clone() };
        for precision in precisions {
            regressor.set_precision(precision)?;
            let bytes = weight_bytes(&regressor, cells, 3 * markers);
            let shared = Arc::new(regressor);
            let mut r =
                Reconstructor::new(shared.clone(), &model.mesh, &model.marker_vertices, ReconstructParams::default())?;
            let (mut predict, mut deform, mut total) = (Vec::new(), Vec::new(), Vec::new());
            let mut mesh_f32_max_mm = 0.0f64;
            for i in 0..a.frames + 10 {
                let row: Vec<f64> = data.input(rng.random_range(0..data.len())).iter().map(|&c| f64::from(c)).collect();
                if !idle.is_zero() {
                    std::thread::sleep(idle);
                }
                let t = Instant::now();
                let m = r.predict(&row)?;
                let tp = t.elapsed();
                let v = r.deform(&m)?;
                let tt = t.elapsed();
                std::hint::black_box(v);
                if i >= 10 {
                    predict.push(ms(tp));
                    deform.push(ms(tt - tp));
                    total.push(ms(tt));
                }
            }
            // After the timed frames, so that the f64 blend's reads do not cool the caches
            // of the frames timed.
            for _ in 0..MESH_CHECKS {
                let row: Vec<f64> = data.input(rng.random_range(0..data.len())).iter().map(|&c| f64::from(c)).collect();
                let v = r.deform(&r.predict(&row)?)?;
                if let Some(exact) = r.exact_mesh() {
                    let worst = v.iter().zip(&exact).map(|(a, b)| dist(*a, *b)).fold(0.0, f64::max);
                    mesh_f32_max_mm = mesh_f32_max_mm.max(worst);
                }
            }
            drop(r);
            regressor = Arc::into_inner(shared).ok_or_else(|| {
                stretchcap_workflows::Error::msg("the reconstructor kept a reference to its regressor")
            })?;
            for v in [&mut predict, &mut deform, &mut total] {
                v.sort_by(f64::total_cmp);
            }
            let mb = bytes as f64 / 1e6;
            let floor = mb * 1e6 / (all * 1e9) * 1e3;
            let floor_cached = mb * 1e6 / (cached_all * 1e9) * 1e3;
            let p = quantile(&predict, 0.5);
            let label = if precision == Precision::F32 { name.clone() } else { format!("{name} ({precision})") };
            rows.push(LiveModel {
                name: label,
                hidden: hidden.clone(),
                precision,
                weights_mb: mb,
                floor_dram_ms: floor,
                floor_cache_ms: floor_cached,
                predict_ms_median: p,
                predict_over_floor: p / floor,
                deform_ms_median: quantile(&deform, 0.5),
                total_ms: TotalMs {
                    median: quantile(&total, 0.5),
                    p90: quantile(&total, 0.9),
                    p99: quantile(&total, 0.99),
                    max: total.last().copied().unwrap_or(f64::NAN),
                },
                mesh_f32_max_mm,
            });
        }
    }
    Ok(LiveFigures {
        layout: loaded.layout.name.clone(),
        cells,
        markers,
        mesh_vertices: model.mesh.len(),
        threads: rayon::current_num_threads(),
        read_gb_s_dram_one_thread: one,
        read_gb_s_dram: all,
        read_gb_s_cached_one_thread: cached_one,
        read_gb_s_cached: cached_all,
        frames: a.frames,
        idle_ms: a.idle_ms,
        models: rows,
    })
}

impl Table for LiveFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(
            out,
            "{}: {} cells, {} markers, {} mesh vertices; read bandwidth from DRAM (512 MB) {:.1} GB/s on one thread, {:.1} GB/s on {}; of a 43 MB buffer read again and again {:.1} / {:.1} GB/s",
            self.layout,
            self.cells,
            self.markers,
            self.mesh_vertices,
            self.read_gb_s_dram_one_thread,
            self.read_gb_s_dram,
            self.threads,
            self.read_gb_s_cached_one_thread,
            self.read_gb_s_cached
        );
        if self.idle_ms > 0.0 {
            row!(out, "each of the {} frames timed after {} ms idle (`--idle-ms`)", self.frames, self.idle_ms);
        }
        row!(
            out,
            "| model | weights (MB) | floor from DRAM / from cache (ms) | predict median (ms) | of the DRAM floor | deform median (ms) | total median / p90 / p99 / max (ms) | mesh f32 − f64, max (mm) |"
        );
        row!(out, "|---|---:|---:|---:|---:|---:|---|---:|");
        for m in &self.models {
            row!(
                out,
                "| {} | {:.2} | {:.3} / {:.3} | {:.3} | {:.1}× | {:.2} | {:.2} / {:.2} / {:.2} / {:.2} | {:.1e} |",
                m.name,
                m.weights_mb,
                m.floor_dram_ms,
                m.floor_cache_ms,
                m.predict_ms_median,
                m.predict_over_floor,
                m.deform_ms_median,
                m.total_ms.median,
                m.total_ms.p90,
                m.total_ms.p99,
                m.total_ms.max,
                m.mesh_f32_max_mm
            );
        }
        Ok(())
    }
}
