#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code
//! The MLP: it overfits a tiny set, training is deterministic, a checkpoint resumes exactly,
//! save → load predicts identically, and the fused Adam step equals the textbook one.

use candle_core::{Device, Tensor, Var};
use stretchcap_learn::mlp::{Adam, AdamParams};
use stretchcap_learn::{Dataset, ErrorStats, MlpConfig, MlpTrainer, Regressor, safetensors_bytes, tensors_from_bytes};

/// A nonlinear map from 6 "cells" to 2 "markers" (6 outputs), rows in time order.
fn toy(rows: u64, phase: f32) -> Dataset {
    let mut d = Dataset::new(6, 2);
    for i in 0..rows {
        let t = i as f32 * 0.11 + phase;
        let a = [t.sin(), (0.7 * t).cos(), (1.9 * t).sin(), (0.3 * t).cos()];
        let cells: Vec<f32> = (0..6).map(|c| 20.0 + 3.0 * a[c % 4] * a[(c + 1) % 4] + c as f32).collect();
        let m0 = [40.0 * a[0] * a[1], 10.0 * a[2].powi(2), 5.0];
        let m1 = [30.0 * a[3], -20.0 * a[0] * a[2], 60.0 + 8.0 * a[1]];
        d.push(0, i, &cells, &[m0, m1], &[true, true]).unwrap();
    }
    d
}

fn small(seed: u64, epochs: usize) -> MlpConfig {
    MlpConfig {
        hidden: vec![64, 64],
        batch_size: 16,
        max_epochs: epochs,
        patience: epochs,
        seed,
        adam: AdamParams { learning_rate: 3e-3, ..AdamParams::default() },
        ..MlpConfig::default()
    }
}

fn train(d: &Dataset, v: &Dataset, c: MlpConfig) -> Regressor {
    let mut t = MlpTrainer::new(d, v, c).unwrap();
    while !t.done() {
        t.run_epoch().unwrap();
    }
    Regressor::Mlp(t.finish().unwrap())
}

fn error(m: &Regressor, d: &Dataset) -> f64 {
    ErrorStats::compute(&m.predict(&d.inputs).unwrap(), &d.targets, &d.observed, d.n_markers).unwrap().mean_mm
}

#[test]
fn the_mlp_overfits_a_tiny_set() {
    let d = toy(48, 0.0);
    let zero = vec![0.0; d.targets.len()];
    let spread = ErrorStats::compute(&zero, &d.targets, &d.observed, 2).unwrap().mean_mm;
    let m = train(&d, &Dataset::new(6, 2), small(1, 400));
    let e = error(&m, &d);
    assert!(e < 1.0, "training error {e:.3} mm after 400 epochs on 48 rows (targets {spread:.1} mm from 0)");
}

#[test]
fn the_same_seed_gives_identical_weights_and_another_seed_does_not() {
    let (d, v) = toy(200, 0.0).split_by_time(0.2).unwrap();
    let a = train(&d, &v, small(7, 5)).predict(&v.inputs).unwrap();
    let b = train(&d, &v, small(7, 5)).predict(&v.inputs).unwrap();
    let c = train(&d, &v, small(8, 5)).predict(&v.inputs).unwrap();
    assert_eq!(a, b, "same seed, same data: bit-identical predictions");
    assert_ne!(a, c);
}

#[test]
fn a_resumed_run_equals_an_uninterrupted_one() {
    let (d, v) = toy(200, 0.0).split_by_time(0.2).unwrap();
    let straight = train(&d, &v, small(3, 6)).predict(&v.inputs).unwrap();

    let mut first = MlpTrainer::new(&d, &v, small(3, 6)).unwrap();
    for _ in 0..3 {
        first.run_epoch().unwrap();
    }
    let (tensors, state) = first.checkpoint().unwrap();
    let bytes = safetensors_bytes(&tensors).unwrap();
    let state: stretchcap_learn::TrainerState = serde_json::from_str(&serde_json::to_string(&state).unwrap()).unwrap();
    drop(first);
    let mut resumed = MlpTrainer::resume(&d, &v, small(3, 6), &tensors_from_bytes(&bytes).unwrap(), state).unwrap();
    assert_eq!(resumed.epoch(), 3);
    while !resumed.done() {
        resumed.run_epoch().unwrap();
    }
    let resumed = Regressor::Mlp(resumed.finish().unwrap()).predict(&v.inputs).unwrap();
    assert_eq!(straight, resumed);
}

#[test]
fn save_then_load_predicts_identically_for_every_kind() {
    let (d, v) = toy(240, 0.0).split_by_time(0.2).unwrap();
    let models = vec![
        train(&d, &v, small(2, 3)),
        Regressor::Linear(stretchcap_learn::LinearRegression::fit(&d, 0.0).unwrap()),
        Regressor::Svr(
            stretchcap_learn::SupportVectorRegression::fit(
                &d,
                stretchcap_learn::SvrParams { c: 10.0, epsilon: 0.05, gamma: 0.2 },
            )
            .unwrap(),
        ),
    ];
    for m in models {
        let (tensors, meta) = m.to_parts().unwrap();
        let bytes = safetensors_bytes(&tensors).unwrap();
        let meta = serde_json::from_str(&serde_json::to_string(&meta).unwrap()).unwrap();
        let back = Regressor::from_parts(&tensors_from_bytes(&bytes).unwrap(), &meta).unwrap();
        assert_eq!(m.predict(&v.inputs).unwrap(), back.predict(&v.inputs).unwrap(), "{:?}", m.kind());
    }
}

#[test]
fn the_mlp_beats_linear_regression_on_a_nonlinear_map() {
    let (d, v) = toy(600, 0.0).split_by_time(0.2).unwrap();
    let lr = error(&Regressor::Linear(stretchcap_learn::LinearRegression::fit(&d, 0.0).unwrap()), &v);
    let mlp = error(&train(&d, &v, small(5, 150)), &v);
    assert!(mlp < lr, "MLP {mlp:.2} mm vs linear {lr:.2} mm");
}

/// Adam as Kingma & Ba write it, with L2 added to the gradient, one scalar at a time.
fn reference_adam(p: &mut [f32], grads: &[Vec<f32>], a: AdamParams) {
    let (mut m, mut v) = (vec![0f64; p.len()], vec![0f64; p.len()]);
    let mut q: Vec<f64> = p.iter().map(|&x| f64::from(x)).collect();
    for (t, g) in grads.iter().enumerate() {
        let t = (t + 1) as i32;
        for i in 0..q.len() {
            let gi = f64::from(g[i]) + a.weight_decay * q[i];
            m[i] = a.beta1 * m[i] + (1.0 - a.beta1) * gi;
            v[i] = a.beta2 * v[i] + (1.0 - a.beta2) * gi * gi;
            let mh = m[i] / (1.0 - a.beta1.powi(t));
            let vh = v[i] / (1.0 - a.beta2.powi(t));
            q[i] -= a.learning_rate * mh / (vh.sqrt() + a.eps);
        }
    }
    for (x, y) in p.iter_mut().zip(q) {
        *x = y as f32;
    }
}

#[test]
fn the_fused_adam_step_equals_the_textbook_one() {
    let a = AdamParams { learning_rate: 0.01, weight_decay: 0.1, ..AdamParams::default() };
    let start: Vec<f32> = (0..70_000).map(|i| ((i % 97) as f32 - 48.0) * 0.01).collect();
    let var = Var::from_tensor(&Tensor::from_slice(&start, start.len(), &Device::Cpu).unwrap()).unwrap();
    let mut adam = Adam::new(vec![var.clone()], a).unwrap();
    let mut grads_seen = Vec::new();
    for _ in 0..5 {
        // loss = Σ (p − 1)³ / 3 → gradient (p − 1)², a non-trivial function of the parameters.
        let loss =
            (var.as_tensor() - 1.0).unwrap().powf(3.0).unwrap().sum_all().unwrap().affine(1.0 / 3.0, 0.0).unwrap();
        let grads = loss.backward().unwrap();
        grads_seen.push(grads.get(var.as_tensor()).unwrap().to_vec1::<f32>().unwrap());
        adam.step(&grads).unwrap();
    }
    // Replay the same gradients through the reference.
    let mut expect = start.clone();
    reference_adam(&mut expect, &grads_seen, a);
    let got = var.as_tensor().to_vec1::<f32>().unwrap();
    let worst = got.iter().zip(&expect).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    assert!(worst < 1e-5, "largest difference {worst}");
    let moved = got.iter().zip(&start).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    assert!(moved > 0.01, "the parameters moved ({moved})");
}

/// The network's spread of predictions, for scaling the q8 tolerance.
fn spread(p: &[f32]) -> f32 {
    let mean = p.iter().sum::<f32>() / p.len() as f32;
    (p.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / p.len() as f32).sqrt()
}

#[test]
fn folding_batch_norm_into_the_next_layer_predicts_what_the_network_does() {
    let (d, v) = toy(300, 0.0).split_by_time(0.2).unwrap();
    let config = MlpConfig { hidden: vec![40, 50], ..small(4, 20) };
    let Regressor::Mlp(m) = train(&d, &v, config) else { unreachable!() };
    let z = m.inputs.applied(&v.inputs);
    let plain = m.net.predict_standardized(&z).unwrap();
    let folded = stretchcap_learn::FoldedMlp::new(&m.net).unwrap().predict_standardized(&z).unwrap();
    let worst = plain.iter().zip(&folded).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-4 * spread(&plain).max(1.0), "folded differs by {worst}");
}

#[test]
fn q8_predicts_close_to_f32_and_switching_back_restores_f32_exactly() {
    let (d, v) = toy(400, 0.0).split_by_time(0.2).unwrap();
    let mut m = train(&d, &v, MlpConfig { hidden: vec![64, 64, 32], ..small(6, 40) });
    let f32_out = m.predict(&v.inputs).unwrap();
    m.set_precision(stretchcap_learn::Precision::Q8).unwrap();
    assert_eq!(m.precision(), stretchcap_learn::Precision::Q8);
    let q8_out = m.predict(&v.inputs).unwrap();
    let mean_diff = f32_out.iter().zip(&q8_out).map(|(a, b)| (a - b).abs()).sum::<f32>() / f32_out.len() as f32;
    let s = spread(&f32_out);
    assert!(mean_diff > 0.0, "q8 should not be bit-identical to f32");
    assert!(mean_diff < 0.01 * s, "q8 differs from f32 by {mean_diff} mm on average (outputs spread {s} mm)");
    m.set_precision(stretchcap_learn::Precision::F32).unwrap();
    assert_eq!(m.predict(&v.inputs).unwrap(), f32_out);
    // The baselines refuse it, naming the kind.
    let mut lr = Regressor::Linear(stretchcap_learn::LinearRegression::fit(&d, 0.0).unwrap());
    let e = lr.set_precision(stretchcap_learn::Precision::Q8).unwrap_err().to_string();
    assert!(e.contains("q8") && e.contains("linear"), "{e}");
}

/// A new donning that gains and shifts every cell's reading: the MLP calibrated from a short
/// labeled stretch of it (through the frozen network) gets back most of the error the
/// shift cost, and its folded scaling predicts through the ordinary path.
#[test]
fn a_calibrated_mlp_recovers_most_of_a_donnings_input_shift() {
    use stretchcap_learn::calibrate::fit_input_affine;
    let (d, v) = toy(600, 0.0).split_by_time(0.2).unwrap();
    let mut m = train(&d, &v, small(5, 60));
    let donned = |set: &Dataset| {
        let mut s = set.clone();
        for row in s.inputs.chunks_exact_mut(6) {
            for (c, x) in row.iter_mut().enumerate() {
                *x = *x * (1.0 + 0.03 * (c as f32 - 2.5) / 2.5) + 0.5 * ((c % 3) as f32 - 1.0);
            }
        }
        s
    };
    let test = toy(300, 40.0);
    let (e0, e1) = (error(&m, &test), error(&m, &donned(&test)));
    let (fit, held) = donned(&toy(200, 80.0)).split_by_time(0.25).unwrap();
    let f = fit_input_affine(&m, &fit, &held).unwrap();
    let scaling = f.affine.fold(m.input_scaling()).unwrap();
    m.set_input_scaling(scaling).unwrap();
    let e2 = error(&m, &donned(&test));
    eprintln!(
        "undonned {e0:.2} mm, donned {e1:.2} mm, calibrated {e2:.2} mm ({} steps, held-out rms {:?})",
        f.steps, f.held_out_rms_mm
    );
    assert!(e1 > e0 + 3.0, "the shift costs too little to test: {e0} → {e1}");
    assert!(e2 < e0 + 0.25 * (e1 - e0), "calibrated {e2} mm, undonned {e0}, donned {e1}");
}
