//! The sensor's electrical truth: each cell's capacitance from its triangles' areas
//! (paper eq. 7) and a plate-capacitor rest value, plus the effects the paper's model leaves
//! out: the rest value's spread from fabrication, fringe fields, electrode resistance, a slow
//! baseline drift and body-contact spikes.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp, StandardNormal};
use stretchcap_sensor::Layout;
use stretchcap_sensor::physics::plate_capacitance_pf;

use crate::motion::SmoothSignal;
pub use crate::scenario::spec::PAPER_RESISTANCE_BIAS;
use crate::scenario::spec::SensorSpec;

/// Palmer's edge correction for a square parallel-plate capacitor of side `w` and gap `d`
/// (same units): the factor by which fringe fields raise `ε A / d`.
pub fn palmer_factor(w: f64, d: f64) -> f64 {
    let side = 1.0 + d / (std::f64::consts::PI * w) * (1.0 + (std::f64::consts::TAU * w / d).ln());
    side * side
}

/// A touch of the body through the nylon sock: extra capacitance on a few cells for a moment.
#[derive(Clone, Debug, PartialEq)]
pub struct Spike {
    /// Start, s into the take.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// The cells touched.
    pub cells: Vec<usize>,
    /// Extra capacitance on each, pF.
    pub pf: f64,
}

/// Capacitance truth for one layout.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorPhysics {
    rest_pf: Vec<f64>,
    far: Vec<f64>,
    bias: f64,
    /// Each cell's side (√area) over the dielectric's thickness and its Palmer factor at
    /// rest, when fringing is on.
    fringe: Option<Vec<(f64, f64)>>,
    drift: Drift,
    spikes: Vec<Spike>,
}

/// The slow baseline drift: one signal common to every cell and one per cell.
#[derive(Clone, Debug, PartialEq)]
struct Drift {
    common: Option<SmoothSignal>,
    own: Vec<SmoothSignal>,
}

impl Drift {
    fn new(cells: usize, spec: &SensorSpec, duration_s: f64, seed: u64) -> Drift {
        let d = spec.drift;
        if !(d > 0.0 && d.is_finite()) {
            return Drift { common: None, own: vec![] };
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(6);
        let every = spec.drift_interval_s.max(1.0);
        let common = SmoothSignal::new(&mut rng, duration_s, every, -d, d, 0.0);
        let own = (0..cells).map(|_| SmoothSignal::new(&mut rng, duration_s, every, -d / 2.0, d / 2.0, 0.0)).collect();
        Drift { common: Some(common), own }
    }

    /// Cell `c`'s relative drift at `t_s`.
    fn at(&self, c: usize, t_s: f64) -> f64 {
        let Some(common) = &self.common else { return 0.0 };
        common.value(t_s) + self.own.get(c).map_or(0.0, |s| s.value(t_s))
    }
}

impl SensorPhysics {
    /// The physics of `layout` with `spec`, spikes drawn from `seed` over `duration_s`.
    pub fn new(layout: &Layout, spec: &SensorSpec, duration_s: f64, seed: u64) -> SensorPhysics {
        // The spread is the sheet's, not the take's: one layout is one fabricated sheet, so
        // every take of it shares the draw.
        let mut rng = ChaCha8Rng::seed_from_u64(sheet_seed(&layout.name));
        rng.set_stream(5);
        let aspect: Vec<f64> = layout.cells.iter().map(|c| c.area_mm2.max(0.0).sqrt() / spec.dielectric_mm).collect();
        let rest_pf = layout
            .cells
            .iter()
            .zip(&aspect)
            .map(|(c, &a)| {
                let plate = plate_capacitance_pf(c.area_mm2, spec.epsilon_r, spec.dielectric_mm);
                let fringe = if spec.fringing { palmer_factor(a, 1.0) } else { 1.0 };
                let spread = 1.0 + spec.c0_spread * rng.sample::<f64, _>(StandardNormal);
                plate * fringe * spread.max(0.5)
            })
            .collect();
        SensorPhysics {
            rest_pf,
            far: far_from_pads(layout),
            bias: spec.resistance_bias,
            fringe: spec.fringing.then(|| aspect.iter().map(|&a| (a, palmer_factor(a, 1.0))).collect()),
            drift: Drift::new(layout.cells.len(), spec, duration_s, seed),
            spikes: spikes(layout, spec, duration_s, seed),
        }
    }

    /// Each cell's rest capacitance, pF: a plate capacitor of the cell's area (paper eq. 1),
    /// raised by its fringe fields and spread by fabrication.
    pub fn rest_pf(&self) -> &[f64] {
        &self.rest_pf
    }

    /// The spikes of the take.
    pub fn spikes(&self) -> &[Spike] {
        &self.spikes
    }

    /// The model's truth: `C = C0 · ratio` for each cell's eq.-7 capacitance ratio.
    pub fn model_pf(&self, ratios: &[f64]) -> Vec<f64> {
        self.rest_pf.iter().zip(ratios).map(|(c0, r)| c0 * r).collect()
    }

    /// What the electrodes really present to the board at `t_s`: the model's truth with the
    /// fringe fields' share following the edge rather than the area, less the
    /// electrode-resistance bias, drifted, plus any body-contact spike.
    pub fn seen_pf(&self, ratios: &[f64], t_s: f64) -> Vec<f64> {
        let mut c: Vec<f64> = self
            .rest_pf
            .iter()
            .zip(ratios)
            .zip(&self.far)
            .enumerate()
            .map(|(k, ((c0, r), far))| {
                // Under stretch a cell's area grows by s = √r (eq. 7 for uniform stretch),
                // its side by √s and its gap shrinks by 1/s.
                let s = r.max(0.0).sqrt();
                let fringe = self.fringe.as_ref().map_or(1.0, |f| {
                    let (aspect, at_rest) = f[k];
                    palmer_factor(aspect * s.sqrt(), 1.0 / s.max(1e-6)) / at_rest
                });
                let resistance = (1.0 - self.bias * far * s).max(0.0);
                c0 * r * fringe * resistance * (1.0 + self.drift.at(k, t_s))
            })
            .collect();
        for s in self.spikes.iter().filter(|s| s.start_s <= t_s && t_s < s.end_s) {
            for &cell in &s.cells {
                c[cell] += s.pf;
            }
        }
        c
    }
}

/// A seed from a sheet's name (FNV-1a), the same on every run and machine.
fn sheet_seed(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// Each cell's distance along its two strips from their pads, as a fraction of the largest:
/// a far cell is fed through more electrode resistance. Strips without a pad count half.
fn far_from_pads(layout: &Layout) -> Vec<f64> {
    let along = |pad: Option<[f64; 2]>, p: [f64; 2]| pad.map(|q| (q[0] - p[0]).hypot(q[1] - p[1]));
    let raw: Vec<(Option<f64>, Option<f64>)> = layout
        .cells
        .iter()
        .map(|c| (along(layout.top[c.top].pad, c.centroid), along(layout.bottom[c.bottom].pad, c.centroid)))
        .collect();
    let max = raw.iter().flat_map(|(a, b)| [*a, *b]).flatten().fold(0.0, f64::max);
    raw.iter()
        .map(|(a, b)| {
            let f = |d: Option<f64>| if max > 0.0 { d.map_or(0.5, |d| d / max) } else { 0.5 };
            0.5 * (f(*a) + f(*b))
        })
        .collect()
}

fn spikes(layout: &Layout, spec: &SensorSpec, duration_s: f64, seed: u64) -> Vec<Spike> {
    let rate = spec.spikes_per_min / 60.0;
    let (Ok(gap), Ok(length)) = (Exp::new(rate), Exp::new(1e3 / spec.spike_ms.max(1.0))) else {
        return vec![];
    };
    if rate.is_nan() || rate <= 0.0 || layout.cells.is_empty() {
        return vec![];
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(3);
    let mut out = Vec::new();
    let mut t: f64 = gap.sample(&mut rng);
    while t < duration_s {
        let at = layout.cells[rng.random_range(0..layout.cells.len())].centroid;
        let cells = (0..layout.cells.len())
            .filter(|&c| {
                let p = layout.cells[c].centroid;
                (p[0] - at[0]).hypot(p[1] - at[1]) < 25.0
            })
            .collect();
        let end = t + length.sample(&mut rng);
        out.push(Spike { start_s: t, end_s: end, cells, pf: spec.spike_pf * rng.random_range(0.5..1.5) });
        t = end + gap.sample(&mut rng);
    }
    out
}
