//! Each cell's baseline (`C0` of eq. 7) kept matched to the model over a session: re-zeroed
//! on request while the user holds the rest pose, and followed through the moments the
//! prediction stays at rest (drift tracking).
//!
//! The correction is a gain per cell on the raw readings, `c' = gain ⊙ c`, with
//! `gain = reference / rest reading`: the reference is the rest reading the model's inputs
//! are matched to, the rest reading the median of a window of rounds at rest.
//! * A re-zero takes the rounds of the next `window_s` seconds, whatever they predict (the
//!   user was asked to hold still), and matches them to the model's expected rest (the
//!   card's rest baseline), or, for a model without one, makes them the reference.
//! * Drift tracking takes a window of `window_s` seconds in which every round predicts the
//!   markers within `near_rest_mm` of the model's rest prediction and the cells hold still:
//!   the median over the cells of their readings' spread (10th to 90th percentile over the
//!   median) is at most `still_cells_frac`. A prediction near rest alone also passes a
//!   sheet moving through the rest pose, whose cells are not at their rest. The first such
//!   window of a session with no re-zero yet sets the reference (the baseline is taken as
//!   right at the session's start); each later one sets the gains.
//! * A drift update trusts the sheet's common drift more than each cell's own: a held rest
//!   repeats only to a few per cent per cell (the tissue under the sheet goes on moving),
//!   more than a warming sheet drifts on its own. So the gains are the median over the cells
//!   of reference over reading, times each cell's own ratio to that median limited to
//!   `max_cell_drift` either way.
//! * A drift window whose common gain differs from the one in force by more than
//!   `max_common_step` is not taken. A warming sheet drifts by tenths of a per cent per
//!   kelvin; a pose held still near rest (it passes both tests above now and then) can read
//!   several per cent off the rest. Once such gains are in force, the rounds of a true rest
//!   no longer predict the rest and nothing corrects them; the bound keeps them out.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use stretchcap_learn::calibrate::median;

/// How the baseline is kept.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaselineParams {
    /// Follow the drift through rest moments (a re-zero works either way).
    pub track_drift: bool,
    /// Length of a rest moment and of a re-zero, s.
    pub window_s: f64,
    /// Fewest rounds a window needs.
    pub min_rounds: usize,
    /// Largest mean distance of a round's predicted markers from the rest prediction for it
    /// to count as at rest, mm.
    pub near_rest_mm: f64,
    /// Least time between two drift updates, s.
    pub every_s: f64,
    /// Largest 90th-percentile distance of a re-zero's predictions from their median before
    /// it is refused as moved, mm.
    pub still_mm: f64,
    /// Largest median over the cells of their readings' spread over a drift window (10th
    /// to 90th percentile, as a fraction of their median) for the window to count as held
    /// still.
    pub still_cells_frac: f64,
    /// Largest departure of one cell's drift gain from the sheet's common one, as a fraction.
    pub max_cell_drift: f64,
    /// Largest change of the sheet's common gain one drift window may make, as a fraction:
    /// a window that asks for more is a pose held still near rest, not rest.
    pub max_common_step: f64,
}

impl Default for BaselineParams {
    /// Drift tracking off; windows of 2 s and at least 8 rounds; at rest within 3 mm with
    /// the cells' median spread within 4 %; a cell's drift within 2 % of the common one; a
    /// window moving the common gain by at most 3 %; an update at most every 10 s; a
    /// re-zero refused beyond 5 mm of movement.
    fn default() -> Self {
        BaselineParams {
            track_drift: false,
            window_s: 2.0,
            min_rounds: 8,
            near_rest_mm: 3.0,
            every_s: 10.0,
            still_mm: 5.0,
            still_cells_frac: 0.04,
            max_cell_drift: 0.02,
            max_common_step: 0.03,
        }
    }
}

/// What made an update.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineTrigger {
    /// A re-zero on request.
    Rezero,
    /// The first rest moment of a session without a re-zero: the reference set, the gains
    /// left as they were.
    Reference,
    /// A later rest moment: the drift followed.
    Rest,
}

impl BaselineTrigger {
    /// The trigger's name as `baseline_corrections` records it.
    pub fn as_str(self) -> &'static str {
        match self {
            BaselineTrigger::Rezero => "rezero",
            BaselineTrigger::Reference => "reference",
            BaselineTrigger::Rest => "rest",
        }
    }
}

/// One change of the correction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaselineUpdate {
    /// What made it.
    pub trigger: BaselineTrigger,
    /// The window's first and last rounds' host times, ns.
    pub window_ns: [u64; 2],
    /// Rounds in the window.
    pub rounds: usize,
    /// The per-cell gains from now on.
    pub gains: Vec<f64>,
}

/// What one round changed: an update, or a re-zero that ended without one.
pub type BaselineChange = Result<BaselineUpdate, RezeroError>;

/// Why a re-zero was not made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RezeroError {
    /// Another is collecting its rounds.
    #[error("a re-zero is already collecting its rounds")]
    Busy,
    /// The predictions moved during it.
    #[error(
        "the sensor moved during the re-zero: its predictions spread {spread_mm:.1} mm (90th percentile; at most {limit_mm} mm): hold still and ask again"
    )]
    Moved {
        /// The spread, mm.
        spread_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// Too few rounds came in its window.
    #[error("only {rounds} rounds in {window_s} s (at least {min} are needed)")]
    TooFew {
        /// Rounds that came.
        rounds: usize,
        /// The window, s.
        window_s: f64,
        /// Rounds needed.
        min: usize,
    },
    /// A reading was not positive and finite.
    #[error("cell {cell} read {value} pF at rest")]
    Reading {
        /// The cell.
        cell: usize,
        /// Its median reading, pF.
        value: f64,
    },
}

/// A re-zero collecting its rounds.
#[derive(Debug)]
struct Pending {
    until_ns: Option<u64>,
    rounds: Vec<(u64, Vec<f64>, Vec<[f64; 3]>)>,
}

/// The per-cell correction of one session's readings.
#[derive(Debug)]
pub struct BaselineTracker {
    params: BaselineParams,
    expected_rest_pf: Option<Vec<f64>>,
    rest_markers: Option<Vec<[f64; 3]>>,
    reference: Option<Vec<f64>>,
    gains: Vec<f64>,
    window: VecDeque<(u64, Vec<f64>)>,
    rest_since_ns: Option<u64>,
    last_update_ns: Option<u64>,
    pending: Option<Pending>,
}

impl BaselineTracker {
    /// A tracker for `cells` cells, with no correction yet. `expected_rest_pf`: the rest
    /// reading the model was trained (or calibrated) to; `rest_markers`: what the model
    /// predicts from it (drift tracking needs it to know a rest moment).
    pub fn new(
        cells: usize,
        params: BaselineParams,
        expected_rest_pf: Option<Vec<f64>>,
        rest_markers: Option<Vec<[f64; 3]>>,
    ) -> BaselineTracker {
        BaselineTracker {
            params,
            expected_rest_pf: expected_rest_pf.filter(|r| r.len() == cells),
            rest_markers,
            reference: None,
            gains: vec![1.0; cells],
            window: VecDeque::new(),
            rest_since_ns: None,
            last_update_ns: None,
            pending: None,
        }
    }

    /// The settings.
    pub fn params(&self) -> &BaselineParams {
        &self.params
    }

    /// The gains in force.
    pub fn gains(&self) -> &[f64] {
        &self.gains
    }

    /// Whether drift tracking can run: it is on and there is a rest prediction to compare with.
    pub fn tracks_drift(&self) -> bool {
        self.params.track_drift && self.rest_markers.is_some()
    }

    /// `cells_pf` corrected by the gains in force (in place).
    pub fn correct(&self, cells_pf: &mut [f64]) {
        for (c, g) in cells_pf.iter_mut().zip(&self.gains) {
            *c *= g;
        }
    }

    /// Starts a re-zero over the rounds of the next `window_s` seconds (the first round
    /// observed after this starts it).
    pub fn request_rezero(&mut self) -> Result<(), RezeroError> {
        if self.pending.is_some() {
            return Err(RezeroError::Busy);
        }
        self.pending = Some(Pending { until_ns: None, rounds: Vec::new() });
        Ok(())
    }

    /// Whether a re-zero is collecting rounds.
    pub fn rezeroing(&self) -> bool {
        self.pending.is_some()
    }

    /// Takes one round: its host time, its raw readings (pF) and the markers the model
    /// predicted from them as corrected. Returns what changed, if anything: an update, or
    /// a re-zero that finished with an error.
    pub fn observe(&mut self, t_ns: u64, raw_pf: &[f64], predicted: &[[f64; 3]]) -> Option<BaselineChange> {
        if raw_pf.len() != self.gains.len() {
            return None;
        }
        let window_ns = (self.params.window_s * 1e9) as u64;
        if let Some(p) = &mut self.pending {
            let until = *p.until_ns.get_or_insert(t_ns.saturating_add(window_ns));
            if t_ns <= until {
                p.rounds.push((t_ns, raw_pf.to_vec(), predicted.to_vec()));
                return None;
            }
            let p = self.pending.take()?;
            return Some(self.finish_rezero(p));
        }
        if !self.tracks_drift() {
            return None;
        }
        let at_rest =
            self.rest_markers.as_deref().is_some_and(|r| mean_distance(predicted, r) <= self.params.near_rest_mm);
        if !at_rest {
            self.window.clear();
            self.rest_since_ns = None;
            return None;
        }
        let since = *self.rest_since_ns.get_or_insert(t_ns);
        self.window.push_back((t_ns, raw_pf.to_vec()));
        while self.window.front().is_some_and(|w| t_ns.saturating_sub(w.0) > window_ns) {
            self.window.pop_front();
        }
        let due = self.last_update_ns.is_none_or(|l| t_ns.saturating_sub(l) >= (self.params.every_s * 1e9) as u64);
        if t_ns.saturating_sub(since) < window_ns || self.window.len() < self.params.min_rounds || !due {
            return None;
        }
        let first = self.window.front().map_or(t_ns, |w| w.0);
        let rows: Vec<&[f64]> = self.window.iter().map(|w| w.1.as_slice()).collect();
        let (medians, mut spreads) = column_stats(&rows);
        if spreads.is_empty() || median(&mut spreads) > self.params.still_cells_frac {
            return None;
        }
        let reading = match checked_readings(medians) {
            Ok(r) => r,
            Err(e) => {
                self.window.clear();
                self.rest_since_ns = None;
                return Some(Err(e));
            }
        };
        let update = match &self.reference {
            None => {
                self.reference = Some(reading);
                BaselineTrigger::Reference
            }
            Some(reference) => {
                let gains = drift_gains(reference, &reading, self.params.max_cell_drift);
                let step = median(&mut gains.clone()) / median(&mut self.gains.clone());
                if (step - 1.0).abs() > self.params.max_common_step {
                    // Not rest: the gains in force stay, and the window starts again.
                    self.window.clear();
                    self.rest_since_ns = None;
                    return None;
                }
                self.gains = gains;
                BaselineTrigger::Rest
            }
        };
        let out =
            BaselineUpdate { trigger: update, window_ns: [first, t_ns], rounds: rows.len(), gains: self.gains.clone() };
        self.last_update_ns = Some(t_ns);
        self.window.clear();
        self.rest_since_ns = None;
        Some(Ok(out))
    }

    fn finish_rezero(&mut self, p: Pending) -> BaselineChange {
        let n = p.rounds.len();
        if n < self.params.min_rounds {
            return Err(RezeroError::TooFew { rounds: n, window_s: self.params.window_s, min: self.params.min_rounds });
        }
        let markers = p.rounds.first().map_or(0, |r| r.2.len());
        let center: Vec<[f64; 3]> = (0..markers)
            .map(|k| {
                let axis = |a: usize| {
                    let mut v: Vec<f64> = p.rounds.iter().map(|r| r.2[k][a]).collect();
                    median(&mut v)
                };
                [axis(0), axis(1), axis(2)]
            })
            .collect();
        let mut spread: Vec<f64> = p.rounds.iter().map(|r| mean_distance(&r.2, &center)).collect();
        spread.sort_by(f64::total_cmp);
        let p90 = spread.get((n * 9) / 10).copied().unwrap_or(0.0);
        if p90 > self.params.still_mm {
            return Err(RezeroError::Moved { spread_mm: p90, limit_mm: self.params.still_mm });
        }
        let rows: Vec<&[f64]> = p.rounds.iter().map(|r| r.1.as_slice()).collect();
        let reading = per_cell_median(&rows)?;
        let reference = self.expected_rest_pf.clone().unwrap_or_else(|| reading.clone());
        self.gains = reference.iter().zip(&reading).map(|(r, x)| r / x).collect();
        self.reference = Some(reference);
        let (first, last) = (p.rounds.first().map_or(0, |r| r.0), p.rounds.last().map_or(0, |r| r.0));
        self.last_update_ns = Some(last);
        self.window.clear();
        self.rest_since_ns = None;
        Ok(BaselineUpdate {
            trigger: BaselineTrigger::Rezero,
            window_ns: [first, last],
            rounds: n,
            gains: self.gains.clone(),
        })
    }
}

/// Mean distance between matching points of `a` and `b`, mm (infinite when they differ in number).
fn mean_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    if a.len() != b.len() || a.is_empty() {
        return f64::INFINITY;
    }
    let sum: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
        .sum();
    sum / a.len() as f64
}

/// Each column's median over `rows`, and its spread (10th to 90th percentile) as a
/// fraction of that median (infinite for a median that is not positive).
fn column_stats(rows: &[&[f64]]) -> (Vec<f64>, Vec<f64>) {
    let (n, cells) = (rows.len(), rows.first().map_or(0, |r| r.len()));
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    (0..cells)
        .map(|j| {
            let mut v: Vec<f64> = rows.iter().map(|r| r[j]).collect();
            let m = median(&mut v); // sorts `v`
            let (lo, hi) = (v[n / 10], v[(n * 9) / 10]);
            (m, if m > 0.0 { (hi - lo) / m } else { f64::INFINITY })
        })
        .unzip()
}

/// The drift gains from a rest `reading` against the `reference`: the cells' common ratio
/// (their median), times each cell's own ratio to it limited to `1 ± max_cell_drift`.
fn drift_gains(reference: &[f64], reading: &[f64], max_cell_drift: f64) -> Vec<f64> {
    let ratios: Vec<f64> = reference.iter().zip(reading).map(|(r, x)| r / x).collect();
    let common = median(&mut ratios.clone());
    let limit = max_cell_drift.max(0.0);
    ratios.iter().map(|q| common * (q / common).clamp(1.0 - limit, 1.0 + limit)).collect()
}

/// Each column's median over `rows`, refused where it is not a positive, finite reading.
fn per_cell_median(rows: &[&[f64]]) -> Result<Vec<f64>, RezeroError> {
    checked_readings(column_stats(rows).0)
}

/// `medians` as rest readings, refused where one is not positive and finite.
fn checked_readings(medians: Vec<f64>) -> Result<Vec<f64>, RezeroError> {
    match medians.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
        Some(cell) => Err(RezeroError::Reading { cell, value: medians[cell] }),
        None => Ok(medians),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEC: u64 = 1_000_000_000;

    /// Rounds at 10 Hz of a sheet whose cells read `truth ⊙ drift` with ±0.2 % noise.
    fn reading(truth: &[f64], drift: &[f64], k: u64) -> Vec<f64> {
        truth
            .iter()
            .zip(drift)
            .enumerate()
            .map(|(j, (t, d))| t * d * (1.0 + 0.002 * (((k * 7 + j as u64 * 13) % 11) as f64 / 5.0 - 1.0)))
            .collect()
    }

    #[test]
    fn a_rezero_recovers_each_cells_gain_against_the_expected_rest_within_one_per_cent() {
        let expected = vec![5.0, 8.0, 12.0, 20.0];
        let drift = [1.04, 0.97, 1.011, 0.93];
        let rest = vec![[0.0, 0.0, 0.0]; 3];
        let mut t = BaselineTracker::new(4, BaselineParams::default(), Some(expected.clone()), Some(rest.clone()));
        t.request_rezero().unwrap();
        assert_eq!(t.request_rezero(), Err(RezeroError::Busy));
        let mut done = None;
        for k in 0..40 {
            if let Some(u) = t.observe(k * SEC / 10, &reading(&expected, &drift, k), &rest) {
                done = Some(u);
                break;
            }
        }
        let u = done.unwrap().unwrap();
        assert_eq!(u.trigger, BaselineTrigger::Rezero);
        assert_eq!(u.rounds, 21);
        for (g, d) in u.gains.iter().zip(drift) {
            assert!((g * d - 1.0).abs() < 0.01, "gain {g} for a drift of {d}");
        }
        let mut x = reading(&expected, &drift, 99);
        t.correct(&mut x);
        for (c, e) in x.iter().zip(&expected) {
            assert!((c / e - 1.0).abs() < 0.01);
        }
        assert!(!t.rezeroing());
    }

    #[test]
    fn a_rezero_while_moving_or_with_too_few_rounds_is_refused_and_changes_nothing() {
        let expected = vec![5.0, 8.0];
        let mut t = BaselineTracker::new(2, BaselineParams::default(), Some(expected.clone()), None);
        t.request_rezero().unwrap();
        let mut out = None;
        for k in 0..40 {
            let moved = [[k as f64 * 2.0, 0.0, 0.0]];
            if let Some(u) = t.observe(k * SEC / 10, &[5.5, 7.0], &moved) {
                out = Some(u);
                break;
            }
        }
        assert!(matches!(out, Some(Err(RezeroError::Moved { .. }))), "{out:?}");
        assert_eq!(t.gains(), &[1.0, 1.0]);
        t.request_rezero().unwrap();
        let slow = [t.observe(100 * SEC, &[5.5, 7.0], &[[0.0; 3]]), t.observe(103 * SEC, &[5.5, 7.0], &[[0.0; 3]])];
        assert!(matches!(slow[1], Some(Err(RezeroError::TooFew { rounds: 1, .. }))), "{slow:?}");
        assert_eq!(t.gains(), &[1.0, 1.0]);
    }

    #[test]
    fn drift_tracking_takes_the_first_rest_as_reference_and_follows_a_later_drift() {
        let truth = vec![6.0, 9.0, 14.0];
        let rest = vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
        let params = BaselineParams { track_drift: true, ..BaselineParams::default() };
        let mut t = BaselineTracker::new(3, params, None, Some(rest.clone()));
        let away = vec![[11.0, 2.0, 3.0], [14.0, 5.0, 6.0]];
        let mut updates = Vec::new();
        // 5 s at rest, 20 s moving, 5 s at rest after the cells drifted.
        let drift = [1.03, 0.98, 1.006];
        for k in 0..300u64 {
            let s = k as f64 / 10.0;
            let (d, at) = if s < 5.0 {
                ([1.0; 3], &rest)
            } else if s < 25.0 {
                (drift, &away)
            } else {
                (drift, &rest)
            };
            if let Some(u) = t.observe(k * SEC / 10, &reading(&truth, &d, k), at) {
                updates.push(u.unwrap());
            }
        }
        let triggers: Vec<_> = updates.iter().map(|u| u.trigger).collect();
        assert_eq!(triggers, [BaselineTrigger::Reference, BaselineTrigger::Rest], "{updates:?}");
        assert_eq!(updates[0].gains, [1.0; 3]);
        for (g, d) in updates[1].gains.iter().zip(drift) {
            assert!((g * d - 1.0).abs() < 0.01, "gain {g} for a drift of {d}");
        }
        // A cell whose rest reads 10 % off the others' drift is held to 2 % of it.
        let mut odd = BaselineTracker::new(3, params, None, Some(rest.clone()));
        let mut got = Vec::new();
        for k in 0..300u64 {
            let d = if k < 50 { [1.0; 3] } else { [1.01, 1.01, 1.11] };
            if let Some(u) = odd.observe(k * SEC / 10, &reading(&truth, &d, k), &rest) {
                got.push(u.unwrap());
            }
        }
        let last = &got.last().unwrap().gains;
        assert!((last[0] * 1.01 - 1.0).abs() < 0.005 && (last[1] * 1.01 - 1.0).abs() < 0.005, "{last:?}");
        assert!((last[2] * 1.01 - 0.98).abs() < 0.005, "{last:?}");
        // Passing through the rest pose (predicted at rest, cells swinging ±10 % over 4 s),
        // nothing is taken.
        let mut passing = BaselineTracker::new(3, params, None, Some(rest.clone()));
        let swing = |k: u64| [1.0 + 0.1 * (k as f64 * std::f64::consts::PI / 20.0).sin(); 3];
        assert!((0..300).all(|k| passing.observe(k * SEC / 10, &reading(&truth, &swing(k), k), &rest).is_none()));
        // A pose held still near rest that reads 8 % above the reference is not taken as a
        // drift: the gains stay, and a true rest after it is still followed.
        let mut held = BaselineTracker::new(3, params, None, Some(rest.clone()));
        let mut seen = Vec::new();
        for k in 0..400u64 {
            let d = match k {
                0..50 => [1.0; 3],
                50..200 => [1.08; 3],
                _ => [1.01; 3],
            };
            if let Some(u) = held.observe(k * SEC / 10, &reading(&truth, &d, k), &rest) {
                seen.push((k, u.unwrap()));
            }
        }
        assert!(seen.iter().all(|(k, _)| !(50..200).contains(k)), "{seen:?}");
        let last = &seen.last().unwrap().1.gains;
        assert!(last.iter().all(|g| (g * 1.01 - 1.0).abs() < 0.005), "{last:?}");
        // Moving, nothing is taken; off, nothing either.
        let mut off = BaselineTracker::new(3, BaselineParams::default(), None, Some(rest.clone()));
        assert!((0..100).all(|k| off.observe(k * SEC / 10, &truth, &rest).is_none()));
    }
}
