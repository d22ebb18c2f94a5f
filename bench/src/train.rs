//! `stretchcap bench train`: the paper-size MLP's training step (forward + backward as the
//! trainer takes it and through candle's autograd, then the optimizer, timed apart; the
//! fused Adam against candle-nn's AdamW), its epoch, and batch-1 inference latency, on a
//! synthetic set of the paper's wrist size.

use std::time::Instant;

use candle_core::{Device, Tensor};
use candle_nn::Optimizer;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stretchcap_learn::mlp::{Adam, Mlp};
use stretchcap_learn::{Dataset, MlpConfig, MlpTrainer};

use serde::Serialize;
use stretchcap_workflows::quantile::quantile;

use crate::Table;

/// `bench train`'s figures (times of the MLP's training step are medians over the steps).
#[derive(Debug, Clone, Serialize)]
pub struct TrainFigures {
    /// Inputs (cells).
    pub cells: usize,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Outputs (3 per marker).
    pub outputs: usize,
    /// Trainable parameters.
    pub parameters: usize,
    /// Rows per batch.
    pub batch: usize,
    /// Threads of the pool.
    pub threads: usize,
    /// Steps timed.
    pub steps: usize,
    /// Forward + backward of one batch as the trainer takes it (fused blocks, gradients by
    /// hand), ms (median).
    pub forward_backward_ms: f64,
    /// The same through candle's autograd and candle-nn's `BatchNorm`, ms (median).
    pub autograd_forward_backward_ms: f64,
    /// The fused Adam update, ms (median).
    pub fused_adam_ms: f64,
    /// candle-nn's AdamW update, ms (median), for comparison.
    pub candle_adamw_ms: f64,
    /// Forward + backward + the fused Adam, ms (median of the per-step sums).
    pub step_ms: f64,
    /// A whole epoch through the trainer (batching, shuffling, validation), s.
    pub epoch_s: f64,
    /// Training rows of the epoch.
    pub epoch_train_rows: usize,
    /// Steps of the epoch.
    pub epoch_steps: u64,
    /// Validation rows of the epoch.
    pub epoch_validation_rows: usize,
    /// Batch-1 inference in evaluation mode, ms: median.
    pub infer_ms_median: f64,
    /// Batch-1 inference, ms: 95th percentile.
    pub infer_ms_p95: f64,
    /// Batch-1 inference, ms: the slowest call.
    pub infer_ms_max: f64,
    /// Batch-1 calls timed.
    pub infer_calls: usize,
    /// Weights read per second at the median inference, GB/s.
    pub infer_weights_gb_per_s: f64,
}

/// Arguments of `bench train`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct Args {
    /// Rows of the synthetic set (the paper's wrist: 8,800).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 8800))]
    rows: usize,
    /// Cells (inputs).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 92))]
    cells: usize,
    /// Markers (outputs / 3).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 21))]
    markers: usize,
    /// Hidden widths.
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', default_value = "2048,2048,2048,1024"))]
    hidden: Vec<usize>,
    /// Timed training steps per measurement.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 10))]
    steps: usize,
    /// Timed batch-1 predictions.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 300))]
    predictions: usize,
}

fn synthetic(rows: usize, cells: usize, markers: usize) -> stretchcap_workflows::Result<Dataset> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut d = Dataset::new(cells, markers);
    for r in 0..rows {
        let c: Vec<f32> = (0..cells).map(|_| rng.random_range(20.0..40.0)).collect();
        let m: Vec<[f32; 3]> = (0..markers).map(|k| [c[k % cells], c[(k + 1) % cells] * 2.0, 5.0]).collect();
        d.push(0, r as u64, &c, &m, &vec![true; markers])?;
    }
    Ok(d)
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    quantile(&v, 0.5)
}

/// Runs `bench train`.
pub fn run(a: Args) -> stretchcap_workflows::Result<TrainFigures> {
    let config = MlpConfig { hidden: a.hidden.clone(), ..MlpConfig::default() };
    let outputs = 3 * a.markers;
    let params = config.parameters(a.cells, outputs);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let batch: Vec<f32> = (0..config.batch_size * a.cells).map(|_| rng.random_range(-1.0..1.0)).collect();
    let target: Vec<f32> = (0..config.batch_size * outputs).map(|_| rng.random_range(-1.0..1.0)).collect();
    let x = Tensor::from_slice(&batch, (config.batch_size, a.cells), &Device::Cpu)?;
    let y = Tensor::from_slice(&target, (config.batch_size, outputs), &Device::Cpu)?;

    // Forward + backward, then each optimizer, timed apart.
    let net = Mlp::new(&config, a.cells, outputs)?;
    let mut fused = Adam::new(net.trainable(), config.adam)?;
    let mut candle = candle_nn::AdamW::new(
        net.trainable(),
        candle_nn::ParamsAdamW {
            lr: config.adam.learning_rate,
            weight_decay: config.adam.weight_decay,
            ..Default::default()
        },
    )?;
    let (mut fb, mut opt_fused, mut opt_candle) = (Vec::new(), Vec::new(), Vec::new());
    let ones = vec![1.0f32; target.len()];
    let mut autograd = Vec::new();
    for i in 0..a.steps + 1 {
        // candle's autograd of the same loss, for comparison (its gradients are not used).
        let t = Instant::now();
        let loss = ((net.forward(&x, true)? - &y)?.sqr()?.sum_all()? / target.len() as f64)?;
        std::hint::black_box(loss.backward()?);
        let t_autograd = t.elapsed();
        let t = Instant::now();
        let (_, grads) = net.loss_and_gradients(&x, &target, &ones)?;
        let t_fb = t.elapsed();
        let t = Instant::now();
        fused.step(&grads)?;
        let t_fused = t.elapsed();
        let t = Instant::now();
        candle.step(&grads)?;
        let t_candle = t.elapsed();
        if i > 0 {
            autograd.push(ms(t_autograd));
            fb.push(ms(t_fb));
            opt_fused.push(ms(t_fused));
            opt_candle.push(ms(t_candle));
        }
    }
    let steps: Vec<f64> = fb.iter().zip(&opt_fused).map(|(f, o)| f + o).collect();

    // A whole epoch through the trainer (batching, shuffling, validation of 15 %).
    let data = synthetic(a.rows, a.cells, a.markers)?;
    let (train, validation) = data.split_by_time(0.15)?;
    let mut trainer = MlpTrainer::new(&train, &validation, MlpConfig { max_epochs: 1, ..config.clone() })?;
    let t = Instant::now();
    let r = trainer.run_epoch()?;
    let epoch_s = t.elapsed().as_secs_f64();

    // Batch-1 inference in evaluation mode.
    let model = trainer.finish()?;
    let row = data.input(0).to_vec();
    let mut lat = Vec::new();
    for i in 0..a.predictions + 10 {
        let t = Instant::now();
        let p = model.predict(&row)?;
        let d = ms(t.elapsed());
        std::hint::black_box(p);
        if i >= 10 {
            lat.push(d);
        }
    }
    lat.sort_by(f64::total_cmp);
    let med = quantile(&lat, 0.5);
    Ok(TrainFigures {
        cells: a.cells,
        hidden: a.hidden,
        outputs,
        parameters: params,
        batch: config.batch_size,
        threads: rayon::current_num_threads(),
        steps: a.steps,
        forward_backward_ms: median(fb),
        autograd_forward_backward_ms: median(autograd),
        fused_adam_ms: median(opt_fused),
        candle_adamw_ms: median(opt_candle),
        step_ms: median(steps),
        epoch_s,
        epoch_train_rows: train.len(),
        epoch_steps: r.steps,
        epoch_validation_rows: validation.len(),
        infer_ms_median: med,
        infer_ms_p95: quantile(&lat, 0.95),
        infer_ms_max: lat.last().copied().unwrap_or(0.0),
        infer_calls: lat.len(),
        infer_weights_gb_per_s: params as f64 * 4.0 / (med * 1e-3) / 1e9,
    })
}

impl Table for TrainFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(
            out,
            "MLP {} → {:?} → {}: {} parameters ({:.1} MB of f32), batch {}, {} threads; medians of {} steps",
            self.cells,
            self.hidden,
            self.outputs,
            self.parameters,
            self.parameters as f64 * 4.0 / 1e6,
            self.batch,
            self.threads,
            self.steps
        );
        let (f, o, c) = (self.forward_backward_ms, self.fused_adam_ms, self.candle_adamw_ms);
        row!(
            out,
            "forward + backward: {f:.1} ms per step (through candle's autograd: {:.1} ms)",
            self.autograd_forward_backward_ms
        );
        row!(out, "fused Adam step:    {o:.1} ms ({:.0} % of a {:.1} ms step)", 100.0 * o / (f + o), f + o);
        row!(out, "candle-nn AdamW:    {c:.1} ms ({:.0} % of a {:.1} ms step)", 100.0 * c / (f + c), f + c);
        row!(out, "training step (forward + backward + fused Adam): median {:.1} ms", self.step_ms);
        row!(
            out,
            "epoch: {:.1} s for {} training rows ({} steps) and {} validation rows",
            self.epoch_s,
            self.epoch_train_rows,
            self.epoch_steps,
            self.epoch_validation_rows
        );
        row!(
            out,
            "batch-1 inference: median {:.2} ms, p95 {:.2} ms, max {:.2} ms over {} calls ({:.1} GB/s of weights read at the median)",
            self.infer_ms_median,
            self.infer_ms_p95,
            self.infer_ms_max,
            self.infer_calls,
            self.infer_weights_gb_per_s
        );
        Ok(())
    }
}
