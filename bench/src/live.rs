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
use stretchcap_learn::{Dataset, LinearRegression, MlpConfig, MlpTrainer, Regressor};
use stretchcap_reconstruct::{ReconstructParams, Reconstructor};
use stretchcap_stages::label_take::marker_model;

use stretchcap_workflows::quantile::quantile;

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

/// Runs `bench live`.
pub fn run(a: Args, out: &mut dyn std::io::Write) -> stretchcap_workflows::Result<()> {
    let loaded = load_scenario(&a.scenario, None)?;
    let model = marker_model(&loaded.layout, None)?;
    let (cells, markers) = (loaded.layout.cells.len(), model.marker_vertices.len());
    let (one, all) = read_bandwidth(512 << 20);
    let (cached_one, cached_all) = read_bandwidth(43 << 20);
    row!(
        out,
        "{}: {cells} cells, {markers} markers, {} mesh vertices; read bandwidth from DRAM (512 MB) {one:.1} GB/s on one thread, {all:.1} GB/s on {threads}; of a 43 MB buffer read again and again {cached_one:.1} / {cached_all:.1} GB/s",
        loaded.layout.name,
        model.mesh.len(),
        threads = rayon::current_num_threads()
    );
    row!(
        out,
        "| model | weights (MB) | floor from DRAM / from cache (ms) | predict median (ms) | of the DRAM floor | deform median (ms) | total median / p90 / p99 / max (ms) |"
    );
    row!(out, "|---|---:|---:|---:|---:|---:|---|");
    let data = synthetic(cells, markers, 600)?;
    let (train, validation) = data.split_by_time(0.2)?;
    let mut models: Vec<(String, Regressor, usize)> = Vec::new();
    for size in a.sizes.split('/').filter(|s| !s.is_empty()) {
        let hidden: Vec<usize> = size.split(',').map(str::parse).collect::<Result<_, _>>()?;
        let config = MlpConfig { hidden: hidden.clone(), max_epochs: 1, ..MlpConfig::default() };
        let params = config.parameters(cells, 3 * markers);
        let mut trainer = MlpTrainer::new(&train, &validation, config)?;
        trainer.run_epoch()?;
        models.push((format!("MLP {size}"), Regressor::Mlp(trainer.finish()?), params));
    }
    models.push(("linear".into(), Regressor::Linear(LinearRegression::fit(&train, 0.0)?), (cells + 1) * 3 * markers));
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for (name, regressor, params) in models {
        let mut r =
            Reconstructor::new(Arc::new(regressor), &model.mesh, &model.marker_vertices, ReconstructParams::default())?;
        let (mut predict, mut deform, mut total) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..a.frames + 10 {
            let row: Vec<f64> = data.input(rng.random_range(0..data.len())).iter().map(|&c| f64::from(c)).collect();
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
        for v in [&mut predict, &mut deform, &mut total] {
            v.sort_by(f64::total_cmp);
        }
        let mb = params as f64 * 4.0 / 1e6;
        let floor = mb * 1e6 / (all * 1e9) * 1e3;
        let floor_cached = mb * 1e6 / (cached_all * 1e9) * 1e3;
        let p = quantile(&predict, 0.5);
        row!(
            out,
            "| {name} | {mb:.2} | {floor:.3} / {floor_cached:.3} | {p:.3} | {:.1}× | {:.2} | {:.2} / {:.2} / {:.2} / {:.2} |",
            p / floor,
            quantile(&deform, 0.5),
            quantile(&total, 0.5),
            quantile(&total, 0.9),
            quantile(&total, 0.99),
            total.last().copied().unwrap_or(f64::NAN)
        );
    }
    Ok(())
}
