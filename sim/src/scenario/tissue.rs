//! The tissue under the sheet moving on its own: muscle bellies under grip and co-contraction,
//! tendons under finger motion, skin shearing over fascia, the hands holding a balloon. It is
//! the part of the surface's motion that the scenario's drive (joint angles, inflation) does
//! not set, so the sensor reads it only where it changes a cell's area.
//!
//! The field is a few smooth patches fixed in the skin (where a subject's muscles are: drawn
//! from the scenario's name, the same for every take and donning), each moving the skin under
//! it along its own direction (out, around, along) by a signal of its own (drawn from the
//! take's seed). A sheet that slides samples the field at its new place.
//!
//! Beside the patches, the limb's cross-section flattens and rounds (muscle compartments
//! thickening on one side as they thin on the other, a balloon pressed by the holding hands)
//! without its skin stretching: the ring's tangent turns by `b·sin 2u` beyond a circle's
//! (`u` the angle from the oval's axis), so every arc keeps its length exactly and the skin
//! on the axis moves out by `e·r` (`b = 3e/2`, to first order). Its positions are the
//! tangent's integral, a series in Bessel functions (Jacobi–Anger):
//! `r · Σ_n J_n(b) · (cos, sin)((2n+1)u) / (2n+1)`. It is the isometry the paper names as
//! what an area sensor cannot see (Sec. 8).

use std::f64::consts::{PI, TAU};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geom::normalize;
use crate::motion::SmoothSignal;
use crate::scenario::mount::Seat;
use crate::scenario::spec::TissueSpec;

/// One patch of tissue and its motion.
#[derive(Clone, Debug, PartialEq)]
struct Patch {
    /// Where it is on the skin: angle around the limb, rad, and position along it, mm.
    theta: f64,
    z: f64,
    /// Which way it moves the skin: (out, around, along), unit.
    direction: [f64; 3],
    /// How far over time, mm (±).
    amount: SmoothSignal,
}

/// One oval mode of the cross-section: its axis and how flat over time.
#[derive(Clone, Debug, PartialEq)]
struct Oval {
    /// The angle around the limb of the mode's long radius, rad (the subject's).
    axis: f64,
    /// The flattening, relative to the radius (±).
    amount: SmoothSignal,
}

/// The tissue field of one take.
#[derive(Clone, Debug, PartialEq)]
pub struct Tissue {
    patches: Vec<Patch>,
    /// Patch size (σ of its Gaussian footprint), mm.
    scale: f64,
    ovals: Vec<Oval>,
}

impl Tissue {
    /// The field for `spec` under a sheet `length` mm long (along the limb), for the subject
    /// `subject` and a take of `duration_s`; `None` when the spec turns it off. The patches
    /// lie within a patch size of the sheet's written place (the limb's middle), wherever a
    /// donning or a slide puts the sheet.
    pub fn new(spec: &TissueSpec, subject: &str, length: f64, duration_s: f64, rng: &mut ChaCha8Rng) -> Option<Tissue> {
        let patched = spec.motion_mm > 0.0 && spec.motion_mm.is_finite() && spec.patches > 0 && spec.scale_mm > 0.0;
        let ovalized = spec.ovalization > 0.0 && spec.ovalization.is_finite();
        if !(patched || ovalized) {
            return None;
        }
        let mut anatomy = ChaCha8Rng::seed_from_u64(subject_seed(subject));
        let half = 0.5 * length.abs() + spec.scale_mm;
        let (z0, z1) = (-half, half);
        let a = spec.motion_mm;
        let patches: Vec<Patch> = (0..if patched { spec.patches } else { 0 })
            .map(|_| {
                let theta = anatomy.random_range(0.0..TAU);
                let z = if z1 > z0 { anatomy.random_range(z0..=z1) } else { z0 };
                let direction = normalize([(); 3].map(|_| anatomy.random_range(-1.0..1.0)));
                let amount = SmoothSignal::new(rng, duration_s, spec.mean_interval_s, -a, a, 0.0);
                Patch { theta, z, direction, amount }
            })
            .collect();
        // Drawn after the patches, and only when on, so that takes without it are unchanged.
        let ovals = if ovalized {
            let first = anatomy.random_range(0.0..PI);
            let e = spec.ovalization;
            [first, first + PI / 4.0]
                .map(|axis| Oval { axis, amount: SmoothSignal::new(rng, duration_s, spec.mean_interval_s, -e, e, 0.0) })
                .into()
        } else {
            Vec::new()
        };
        Some(Tissue { patches, scale: spec.scale_mm, ovals })
    }

    /// The field at `t`: every patch's and the oval's state, computed once for all seats.
    pub fn at(&self, t: f64) -> TissueAt<'_> {
        let amounts = self.patches.iter().map(|p| p.amount.value(t)).collect();
        let oval = self.oval_at(t).map(|(axis, e)| (axis, OvalRing::new(1.5 * e)));
        TissueAt { tissue: self, amounts, oval }
    }

    /// The two oval modes at `t` as one: its axis (rad) and flattening (relative, ≥ 0).
    fn oval_at(&self, t: f64) -> Option<(f64, f64)> {
        let [a, b] = self.ovals.as_slice() else { return None };
        // a·cos 2(θ − α) + b·cos 2(θ − α − π/4) = e·cos 2(θ − α − β/2), β = atan2(b, a).
        let (va, vb) = (a.amount.value(t), b.amount.value(t));
        let e = va.hypot(vb);
        (e > 0.0).then(|| (a.axis + 0.5 * vb.atan2(va), e))
    }
}

/// The tissue field at one instant.
#[derive(Clone, Debug)]
pub struct TissueAt<'a> {
    tissue: &'a Tissue,
    amounts: Vec<f64>,
    oval: Option<(f64, OvalRing)>,
}

impl TissueAt<'_> {
    /// How far the skin at `seat` has moved: (out, around, along), mm.
    pub fn displacement(&self, seat: &Seat) -> [f64; 3] {
        let Seat::Limb { theta, z, radius } = *seat else { return [0.0; 3] };
        let scale = self.tissue.scale;
        let mut d = [0.0; 3];
        for (p, amount) in self.tissue.patches.iter().zip(&self.amounts) {
            let around = radius * ((theta - p.theta + PI).rem_euclid(TAU) - PI);
            let r2 = around * around + (z - p.z).powi(2);
            let w = (-r2 / (2.0 * scale * scale)).exp();
            if w < 1e-9 {
                continue;
            }
            let s = w * amount;
            for (d, u) in d.iter_mut().zip(p.direction) {
                *d += s * u;
            }
        }
        if let Some((axis, ring)) = &self.oval {
            let [x, y] = ring.point(theta - axis);
            let around = (y.atan2(x) - (theta - axis) + PI).rem_euclid(TAU) - PI;
            d[0] += radius * (x.hypot(y) - 1.0);
            d[1] += radius * around;
        }
        d
    }

    /// The skin point at `seat` where the tissue has moved it (a seat on a table stays).
    pub fn moved(&self, seat: &Seat) -> Seat {
        match *seat {
            Seat::Limb { theta, z, radius } => {
                let [out, around, along] = self.displacement(seat);
                Seat::Limb { theta: theta + around / radius, z: z + along, radius: radius + out }
            }
            table => table,
        }
    }
}

/// Terms of the Bessel series on either side of `n = 0`: `J_n(b)` falls as `(b/2)^n / n!`,
/// below 1e-12 at n = 6 for the flattest oval modelled (b ≤ 0.5).
const OVAL_TERMS: i32 = 6;

/// A unit ring whose tangent turns by `b·sin 2u` beyond a circle's, unit speed in `u`: the
/// ring flattened without stretching, its series' coefficients `J_n(b) / (2n+1)` computed
/// once per instant.
#[derive(Clone, Debug)]
struct OvalRing {
    coefficients: [f64; (2 * OVAL_TERMS + 1) as usize],
}

impl OvalRing {
    fn new(b: f64) -> OvalRing {
        let mut coefficients = [0.0; (2 * OVAL_TERMS + 1) as usize];
        for (c, n) in coefficients.iter_mut().zip(-OVAL_TERMS..=OVAL_TERMS) {
            *c = libm::jn(n, b) / f64::from(2 * n + 1);
        }
        OvalRing { coefficients }
    }

    /// The point at angle `u` from the oval's axis.
    fn point(&self, u: f64) -> [f64; 2] {
        // (cos, sin)((2n+1)u) from n = −OVAL_TERMS upward, by rotations of 2u.
        let k0 = f64::from(1 - 2 * OVAL_TERMS);
        let (mut c, mut s) = ((k0 * u).cos(), (k0 * u).sin());
        let (c2, s2) = ((2.0 * u).cos(), (2.0 * u).sin());
        let (mut x, mut y) = (0.0, 0.0);
        for j in &self.coefficients {
            x += j * c;
            y += j * s;
            (c, s) = (c * c2 - s * s2, s * c2 + c * s2);
        }
        [x, y]
    }
}

/// A seed from the subject's (scenario's) name (FNV-1a), the same on every run and machine.
fn subject_seed(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)) ^ 0x7469_7373
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::V3;

    fn dist(a: V3, b: V3) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    }

    fn spec(motion_mm: f64) -> TissueSpec {
        TissueSpec { motion_mm, ovalization: 0.0, ..TissueSpec::default() }
    }

    #[test]
    fn off_when_its_motion_is_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert!(Tissue::new(&spec(0.0), "wrist", 100.0, 10.0, &mut rng).is_none());
    }

    /// A patch moves the skin under its centre by its signal along its direction, and the
    /// skin a few patch sizes away not at all.
    #[test]
    fn a_patch_moves_the_skin_under_it_and_not_far_away() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let s = TissueSpec { patches: 1, ..spec(3.0) };
        let tissue = Tissue::new(&s, "wrist", 0.0, 30.0, &mut rng).unwrap();
        let p = &tissue.patches[0];
        let radius = 40.0;
        let under = Seat::Limb { theta: p.theta, z: p.z, radius };
        let far = Seat::Limb { theta: p.theta + PI, z: p.z + 6.0 * s.scale_mm, radius };
        let mut largest: f64 = 0.0;
        for k in 0..300 {
            let t = k as f64 * 0.1;
            let d = tissue.at(t).displacement(&under);
            let a = p.amount.value(t);
            for (d, u) in d.iter().zip(p.direction) {
                assert!((d - a * u).abs() < 1e-12);
            }
            largest = largest.max(a.abs());
            assert!(tissue.at(t).displacement(&far).iter().all(|x| x.abs() < 1e-6));
        }
        assert!(largest > 1.0 && largest <= 3.0 + 1e-12, "moved {largest} mm at most");
    }

    /// Where the patches are is the subject's anatomy: the same for every take; how they
    /// move is the take's.
    #[test]
    fn patches_are_the_subjects_and_their_motion_the_takes() {
        let make = |seed: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            Tissue::new(&spec(3.0), "wrist", 120.0, 20.0, &mut rng).unwrap()
        };
        let (a, b) = (make(1), make(2));
        for (p, q) in a.patches.iter().zip(&b.patches) {
            assert_eq!((p.theta, p.z, p.direction), (q.theta, q.z, q.direction));
        }
        assert_ne!(a.patches[0].amount, b.patches[0].amount);
        assert_eq!(a, make(1));
    }

    /// The oval modes keep every arc of the ring at its length while they move its skin by
    /// the flattening times the radius: an isometry.
    #[test]
    fn the_cross_section_flattens_at_constant_perimeter() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let s = TissueSpec { motion_mm: 0.0, ovalization: 0.08, ..TissueSpec::default() };
        let tissue = Tissue::new(&s, "forearm", 100.0, 30.0, &mut rng).unwrap();
        assert!(tissue.patches.is_empty() && tissue.ovals.len() == 2);
        let radius = 40.0;
        let n = 720;
        let ring = |t: f64| -> Vec<V3> {
            let now = tissue.at(t);
            (0..n)
                .map(|k| now.moved(&Seat::Limb { theta: TAU * k as f64 / n as f64, z: 5.0, radius }).position())
                .collect()
        };
        let perimeter = |ring: &[V3]| (0..n).map(|k| dist(ring[k], ring[(k + 1) % n])).sum::<f64>();
        let rest = perimeter(&ring(0.0));
        let mut moved_most: f64 = 0.0;
        for k in 1..300 {
            let t = k as f64 * 0.1;
            let e = tissue.ovals.iter().map(|o| o.amount.value(t).powi(2)).sum::<f64>().sqrt();
            let now = ring(t);
            // Each arc keeps its length: the polygon's perimeter changes only as a chord's
            // sag does with the curvature (1e-6 here), where a stretch of e would change it by e.
            let change = (perimeter(&now) - rest).abs() / rest;
            assert!(change < 1e-5, "perimeter changed by {change} at flattening {e}");
            let moved = now.iter().zip(ring(0.0)).map(|(a, b)| dist(*a, b)).fold(0.0, f64::max);
            moved_most = moved_most.max(moved);
        }
        // Two modes, each moving the skin out by at most e·r: together at most √2·e·r.
        assert!(moved_most > 0.04 * radius && moved_most <= 1.5 * 0.08 * radius, "moved {moved_most} mm at most");
        // The skin on the oval's axis moves out by e·r (to first order in e).
        let t = 7.3;
        let (axis, e) = tissue.oval_at(t).unwrap();
        let on_axis = tissue.at(t).displacement(&Seat::Limb { theta: axis, z: 0.0, radius });
        assert!((on_axis[0] - e * radius).abs() < e * e * radius, "out {} against {}", on_axis[0], e * radius);
        assert!(on_axis[1].abs() < 1e-9, "the axis does not move around");
    }

    /// Off, the take draws what it drew before the modes existed: old takes are unchanged.
    #[test]
    fn without_ovalization_the_patches_are_drawn_as_before() {
        let make = |ovalization: f64| {
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let t = Tissue::new(&TissueSpec { ovalization, ..spec(3.0) }, "wrist", 120.0, 20.0, &mut rng).unwrap();
            (t, rng.random::<u64>())
        };
        let ((plain, after_plain), (oval, _)) = (make(0.0), make(0.05));
        assert!(plain.ovals.is_empty());
        assert_eq!(plain.patches, oval.patches);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let _ = (0..6).map(|_| SmoothSignal::new(&mut rng, 20.0, 1.5, -3.0, 3.0, 0.0)).count();
        assert_eq!(after_plain, rng.random::<u64>());
    }

    /// Moving out changes the seat's radius, around its angle, along its axial position.
    #[test]
    fn a_moved_seat_is_displaced_in_skin_coordinates() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let tissue = Tissue::new(&TissueSpec { patches: 1, ..spec(3.0) }, "elbow", 0.0, 30.0, &mut rng).unwrap();
        let p = tissue.patches[0].clone();
        let seat = Seat::Limb { theta: p.theta, z: p.z, radius: 40.0 };
        let t = (0..300)
            .map(|k| k as f64 * 0.1)
            .max_by(|a, b| p.amount.value(*a).abs().total_cmp(&p.amount.value(*b).abs()))
            .unwrap();
        let now = tissue.at(t);
        let [out, around, along] = now.displacement(&seat);
        let Seat::Limb { theta, z, radius } = now.moved(&seat) else { unreachable!() };
        assert!((radius - 40.0 - out).abs() < 1e-12);
        assert!((40.0 * (theta - p.theta) - around).abs() < 1e-9);
        assert!((z - p.z - along).abs() < 1e-12);
    }
}
