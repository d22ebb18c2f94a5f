//! The deformation models: each maps a vertex's seat on the undeformed limb (or table) to its
//! position and outward normal at time t, driven by seeded smooth signals.

use std::f64::consts::PI;

use rand::Rng;

use crate::geom::{Capsule, V3, add, dot, normalize, scale, sub};
use crate::motion::SmoothSignal;
use crate::scenario::mount::Seat;
use crate::scenario::spec::{DeformationSpec, ElbowSpec, MotionSpec, WristSpec};

/// A deformed vertex: where it is and which way its base surface faces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placed {
    /// Position in the limb frame, mm.
    pub position: V3,
    /// Outward unit normal of the underlying smooth surface (before folds and dents).
    pub normal: V3,
}

/// What the mounted sheet spans, used to scale deformations to it.
#[derive(Clone, Debug, PartialEq)]
pub struct Extent {
    /// Limb radius (limb-borne sensors), mm.
    pub radius: Option<f64>,
    /// Smallest axial (or table y) coordinate, mm.
    pub z_min: f64,
    /// Largest axial (or table y) coordinate, mm.
    pub z_max: f64,
    /// Table x range for flat sensors, mm.
    pub x_range: [f64; 2],
    /// Clip points for the strings scenario (table x, y), spread along the outline.
    pub clip_points: Vec<[f64; 2]>,
}

/// A poke: a dent that grows and recedes at one place.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PokeEvent {
    /// When the finger touches, s.
    pub start: f64,
    /// When it lifts, s.
    pub end: f64,
    /// Where (table x, y), mm.
    pub center: [f64; 2],
    /// The deepest point of the dent, mm.
    pub depth: f64,
}

/// A deformation model with its driving signals.
#[derive(Clone, Debug, PartialEq)]
pub enum Deformation {
    /// See [`DeformationSpec::Inflate`].
    Inflate {
        /// Diameter at the middle over the rest diameter, over time.
        factor: SmoothSignal,
        /// Profile length, mm.
        profile: f64,
    },
    /// See [`DeformationSpec::Bend`].
    Bend {
        /// Flexion, degrees.
        flexion: SmoothSignal,
        /// Deviation, degrees.
        deviation: SmoothSignal,
        /// Relative distal swell.
        swell: SmoothSignal,
        /// Bending region length, mm.
        region: f64,
        /// Joint position, mm.
        center: f64,
        /// Hinge offset toward the inside of the bend, mm.
        hinge: f64,
        /// Fold height at the largest bend, mm.
        fold: f64,
        /// The largest bend angle the spec allows, rad (scales the fold).
        max_angle: f64,
    },
    /// See [`DeformationSpec::Twist`].
    Twist {
        /// Twist, degrees.
        angle: SmoothSignal,
        /// The spec's largest twist, degrees.
        max_deg: f64,
        /// Far-end ellipticity at full supination.
        ellipticity: f64,
        /// The wrist under the distal end, if any.
        wrist: Option<Joint>,
    },
    /// See [`DeformationSpec::Bulge`].
    Bulge {
        /// Height, mm.
        height: SmoothSignal,
        /// Angular half-width, rad.
        width: f64,
        /// Length, mm.
        length: f64,
        /// The largest height, mm.
        max: f64,
        /// The elbow under the distal end, if any.
        elbow: Option<Joint>,
    },
    /// See [`DeformationSpec::Poke`].
    Poke {
        /// The dents, in time order.
        events: Vec<PokeEvent>,
        /// Dent radius, mm.
        radius: f64,
    },
    /// See [`DeformationSpec::Strings`].
    Strings {
        /// Per clip: where, which way it pulls, and how far over time.
        clips: Vec<([f64; 2], [f64; 2], SmoothSignal)>,
        /// Reach, mm.
        reach: f64,
    },
}

/// A joint under the sheet's distal end: the elbow of a bulge scenario (see [`ElbowSpec`])
/// or the wrist of a twist (see [`WristSpec`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Flexion, degrees.
    flexion: SmoothSignal,
    /// The flexion's range, degrees.
    range: [f64; 2],
    /// Bending region, mm.
    region: f64,
    /// Joint position, mm.
    center: f64,
    /// Hinge offset, mm.
    hinge: f64,
    /// Fold at full flexion, mm.
    fold: f64,
    /// Share of the bulge's height that follows the flexion (0 for a wrist).
    follow: f64,
}

impl Joint {
    fn new<R: Rng + ?Sized>(
        rng: &mut R,
        duration_s: f64,
        every: f64,
        range: [f64; 2],
        [region, center, hinge, fold]: [f64; 4],
        follow: f64,
        hold_rest: bool,
    ) -> Joint {
        let rest = 0.0_f64.clamp(range[0].min(range[1]), range[0].max(range[1]));
        let (lo, hi) = if hold_rest { (rest, rest) } else { (range[0], range[1]) };
        Joint {
            flexion: SmoothSignal::new(rng, duration_s, every, lo, hi, rest),
            range,
            region: region.max(1e-6),
            center,
            hinge,
            fold,
            follow: follow.clamp(0.0, 1.0),
        }
    }

    /// The joint held at its rest through `pauses` (see [`SmoothSignal::paused`]).
    fn paused(mut self, pauses: &[[f64; 2]]) -> Joint {
        let rest = 0.0_f64.clamp(self.range[0].min(self.range[1]), self.range[0].max(self.range[1]));
        self.flexion = self.flexion.paused(pauses, rest);
        self
    }

    /// The bend at flexion `f` (degrees) and the fold's height then.
    fn bend(&self, f: f64) -> (Bend, f64) {
        self.bend_toward(f, 0.0)
    }

    /// As [`Joint::bend`], in a flexion plane turned by `turn` (rad) about the limb's axis.
    fn bend_toward(&self, f: f64, turn: f64) -> (Bend, f64) {
        let (s, c) = turn.sin_cos();
        let b = Bend::new(f * c, f * s, self.region, self.center, self.hinge);
        let most = self.range[0].abs().max(self.range[1].abs()).to_radians();
        let fold = if most > 0.0 { self.fold * b.angle / most } else { 0.0 };
        (b, fold)
    }

    /// The bulge's height at flexion `f` when its own signal is at `own` (of `max`).
    fn height(&self, own: f64, f: f64, max: f64) -> f64 {
        let span = self.range[1] - self.range[0];
        let flexed = if span > 0.0 { ((f - self.range[0]) / span).clamp(0.0, 1.0) } else { 0.0 };
        self.follow * max * flexed + (1.0 - self.follow) * own
    }
}

fn scaled(full: [f64; 2], range: [f64; 2]) -> (f64, f64) {
    let span = full[1] - full[0];
    (full[0] + range[0] * span, full[0] + range[1] * span)
}

impl Deformation {
    /// The model for `spec`, its signals drawn from `rng` for a take of `duration_s`.
    pub fn new<R: Rng + ?Sized>(
        spec: &DeformationSpec,
        motion: &MotionSpec,
        extent: &Extent,
        duration_s: f64,
        rng: &mut R,
    ) -> Self {
        let every = motion.mean_interval_s;
        let hold = motion.hold_rest;
        let pauses = motion.rest_pauses.map(|p| p.schedule(duration_s)).unwrap_or_default();
        let pauses = pauses.as_slice();
        // Held at rest, a signal is drawn as ever (the take's other draws stay the same)
        // with its range shut to the rest value. Every signal starts at its rest.
        let signal = |rng: &mut R, full: [f64; 2], start: f64| {
            let (lo, hi) = if hold { (start, start) } else { scaled(full, motion.range) };
            SmoothSignal::new(rng, duration_s, every, lo, hi, start).paused(pauses, start)
        };
        let radius = extent.radius.unwrap_or(40.0);
        match *spec {
            DeformationSpec::Inflate { max_diameter_mm, profile_mm } => Deformation::Inflate {
                factor: signal(rng, [1.0, (max_diameter_mm / (2.0 * radius)).max(1.0)], 1.0),
                profile: profile_mm,
            },
            DeformationSpec::Bend { flexion_deg, deviation_deg, region_mm, center_mm, hinge_mm, fold_mm, swell } => {
                let max_angle = flexion_deg[0]
                    .abs()
                    .max(flexion_deg[1].abs())
                    .hypot(deviation_deg[0].abs().max(deviation_deg[1].abs()))
                    .to_radians();
                let rest = |r: [f64; 2]| 0.0_f64.clamp(r[0].min(r[1]), r[0].max(r[1]));
                Deformation::Bend {
                    flexion: signal(rng, flexion_deg, rest(flexion_deg)),
                    deviation: signal(rng, deviation_deg, rest(deviation_deg)),
                    swell: SmoothSignal::new(rng, duration_s, every * 1.5, 0.0, if hold { 0.0 } else { swell }, 0.0)
                        .paused(pauses, 0.0),
                    region: region_mm,
                    center: center_mm,
                    hinge: hinge_mm,
                    fold: fold_mm,
                    max_angle,
                }
            }
            DeformationSpec::Twist { max_deg, ellipticity, ref wrist } => {
                let angle = signal(rng, [-max_deg, max_deg], 0.0);
                let wrist = wrist.as_ref().map(|w: &WristSpec| {
                    let shape = [w.region_mm, w.center_mm, w.hinge_mm, w.fold_mm];
                    Joint::new(rng, duration_s, every * 1.3, w.flexion_deg, shape, 0.0, hold).paused(pauses)
                });
                Deformation::Twist { angle, max_deg, ellipticity, wrist }
            }
            DeformationSpec::Bulge { max_mm, width_deg, length_mm, ref elbow } => Deformation::Bulge {
                height: signal(rng, [0.0, max_mm], 0.0),
                width: width_deg.to_radians(),
                length: length_mm,
                max: max_mm,
                elbow: elbow.as_ref().map(|e: &ElbowSpec| {
                    let shape = [e.region_mm, e.center_mm, e.hinge_mm, e.fold_mm];
                    Joint::new(rng, duration_s, every * 1.3, e.flexion_deg, shape, e.follow, hold).paused(pauses)
                }),
            },
            DeformationSpec::Poke { max_depth_mm, radius_mm } => {
                let (lo, hi) = if hold { (0.0, 0.0) } else { scaled([0.0, max_depth_mm], motion.range) };
                let margin = radius_mm;
                let (x0, x1) =
                    (extent.x_range[0] + margin, (extent.x_range[1] - margin).max(extent.x_range[0] + margin));
                let (y0, y1) = (extent.z_min + margin, (extent.z_max - margin).max(extent.z_min + margin));
                let mut events = Vec::new();
                let mut t = rng.random_range(0.2..1.0) * every;
                while t < duration_s {
                    let length = every * rng.random_range(0.4..1.0);
                    let center = [rng.random_range(x0..=x1), rng.random_range(y0..=y1)];
                    let depth = if hi > lo { rng.random_range(lo..=hi) } else { lo };
                    if !pauses.iter().any(|p| t < p[1] && t + length > p[0]) {
                        events.push(PokeEvent { start: t, end: t + length, center, depth });
                    }
                    t += length + every * rng.random_range(0.1..0.6);
                }
                Deformation::Poke { events, radius: radius_mm }
            }
            DeformationSpec::Strings { max_pull_mm, reach_mm, .. } => {
                let mid = [0.5 * (extent.x_range[0] + extent.x_range[1]), 0.5 * (extent.z_min + extent.z_max)];
                let clips = extent
                    .clip_points
                    .iter()
                    .map(|&c| {
                        let d = normalize([c[0] - mid[0], c[1] - mid[1], 0.0]);
                        (c, [d[0], d[1]], signal(rng, [0.0, max_pull_mm], 0.0))
                    })
                    .collect();
                Deformation::Strings { clips, reach: reach_mm }
            }
        }
    }

    /// The names of the driving values [`Deformation::drive`] returns.
    pub fn drive_names(&self) -> Vec<String> {
        match self {
            Deformation::Inflate { .. } => vec!["diameter_factor".into()],
            Deformation::Bend { .. } => vec!["flexion_deg".into(), "deviation_deg".into(), "swell".into()],
            Deformation::Twist { wrist: None, .. } => vec!["twist_deg".into()],
            Deformation::Twist { wrist: Some(_), .. } => vec!["twist_deg".into(), "wrist_flexion_deg".into()],
            Deformation::Bulge { elbow: None, .. } => vec!["bulge_mm".into()],
            Deformation::Bulge { elbow: Some(_), .. } => vec!["bulge_mm".into(), "flexion_deg".into()],
            Deformation::Poke { .. } => vec!["depth_mm".into(), "x_mm".into(), "y_mm".into()],
            Deformation::Strings { clips, .. } => (0..clips.len()).map(|i| format!("pull_{i}_mm")).collect(),
        }
    }

    /// How far the motion is through its range at `t`, for what moves with it (the sheet
    /// sliding on the skin): 0 at rest, 1 at the take's fullest, negative for a twist the
    /// other way. Table scenarios (poke, strings) hold the sheet in a frame: 0.
    pub fn activity(&self, t: f64) -> f64 {
        match self {
            Deformation::Inflate { factor, .. } => factor.fraction(t),
            Deformation::Bend { flexion, deviation, .. } => flexion.fraction(t).max(deviation.fraction(t) * 0.5),
            Deformation::Twist { angle, max_deg, .. } => {
                if *max_deg > 0.0 {
                    (angle.value(t) / max_deg).clamp(-1.0, 1.0)
                } else {
                    0.0
                }
            }
            Deformation::Bulge { height, elbow: None, .. } => height.fraction(t),
            Deformation::Bulge { elbow: Some(e), .. } => e.flexion.fraction(t),
            Deformation::Poke { .. } | Deformation::Strings { .. } => 0.0,
        }
    }

    /// The driving values at time `t` (joint angles, heights, pulls).
    pub fn drive(&self, t: f64) -> Vec<f64> {
        match self {
            Deformation::Inflate { factor, .. } => vec![factor.value(t)],
            Deformation::Bend { flexion, deviation, swell, .. } => {
                vec![flexion.value(t), deviation.value(t), swell.value(t)]
            }
            Deformation::Twist { angle, wrist, .. } => {
                let mut d = vec![angle.value(t)];
                d.extend(wrist.as_ref().map(|w| w.flexion.value(t)));
                d
            }
            Deformation::Bulge { height, elbow: None, .. } => vec![height.value(t)],
            Deformation::Bulge { height, elbow: Some(e), max, .. } => {
                let f = e.flexion.value(t);
                vec![e.height(height.value(t), f, *max), f]
            }
            Deformation::Poke { events, .. } => match active_poke(events, t) {
                Some((e, d)) => vec![d, e.center[0], e.center[1]],
                None => vec![0.0, f64::NAN, f64::NAN],
            },
            Deformation::Strings { clips, .. } => clips.iter().map(|c| c.2.value(t)).collect(),
        }
    }

    /// Every seat's deformed position and base normal at time `t`.
    pub fn apply(&self, seats: &[Seat], extent: &Extent, t: f64) -> Vec<Placed> {
        match self {
            Deformation::Inflate { factor, profile } => {
                let k = factor.value(t);
                seats.iter().map(|s| inflate(*s, k, *profile)).collect()
            }
            Deformation::Bend { flexion, deviation, swell, region, center, hinge, fold, max_angle } => {
                let b = Bend::new(flexion.value(t), deviation.value(t), *region, *center, *hinge);
                let fold_h = if *max_angle > 0.0 { fold * b.angle / max_angle } else { 0.0 };
                let sw = swell.value(t);
                seats.iter().map(|s| b.apply(*s, fold_h, sw)).collect()
            }
            Deformation::Twist { angle, max_deg, ellipticity, wrist } => {
                let deg = angle.value(t);
                // The hand turns with the forearm's far end, and so does its flexion plane.
                let hand = wrist.as_ref().map(|w| w.bend_toward(w.flexion.value(t), deg.to_radians()));
                let tau = deg.to_radians();
                let supination = if *max_deg > 0.0 { 0.5 * (1.0 + (deg / max_deg).clamp(-1.0, 1.0)) } else { 0.0 };
                let span = (extent.z_max - extent.z_min).max(1e-9);
                seats
                    .iter()
                    .map(|s| match *s {
                        Seat::Limb { theta, z, radius } => {
                            let u = ((z - extent.z_min) / span).clamp(0.0, 1.0);
                            let w = u * u * (3.0 - 2.0 * u);
                            let radius = radius * (1.0 + ellipticity * supination * w * (2.0 * theta).cos());
                            let seat = Seat::Limb { theta: theta + tau * w, z, radius };
                            match &hand {
                                Some((b, fold)) => b.apply(seat, *fold, 0.0),
                                None => Placed { position: seat.position(), normal: seat.normal() },
                            }
                        }
                        table => Placed { position: table.position(), normal: table.normal() },
                    })
                    .collect()
            }
            Deformation::Bulge { height, width, length, max, elbow } => {
                let own = height.value(t);
                match elbow {
                    None => seats.iter().map(|s| placed(bulge(*s, own, *width, *length, *max))).collect(),
                    Some(e) => {
                        let f = e.flexion.value(t);
                        let h = e.height(own, f, *max);
                        let (b, fold) = e.bend(f);
                        seats.iter().map(|s| b.apply(bulge(*s, h, *width, *length, *max), fold, 0.0)).collect()
                    }
                }
            }
            Deformation::Poke { events, radius } => {
                let active = active_poke(events, t);
                seats
                    .iter()
                    .map(|s| {
                        let mut p = s.position();
                        if let Some((e, d)) = active {
                            let r2 = (p[0] - e.center[0]).powi(2) + (p[1] - e.center[1]).powi(2);
                            p[2] -= d * (-r2 / (2.0 * radius * radius)).exp();
                        }
                        Placed { position: p, normal: s.normal() }
                    })
                    .collect()
            }
            Deformation::Strings { clips, reach } => {
                let pulls: Vec<f64> = clips.iter().map(|c| c.2.value(t)).collect();
                seats
                    .iter()
                    .map(|s| {
                        let mut p = s.position();
                        for ((c, d, _), pull) in clips.iter().zip(&pulls) {
                            let r2 = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2);
                            let w = pull * (-r2 / (2.0 * reach * reach)).exp();
                            p[0] += w * d[0];
                            p[1] += w * d[1];
                        }
                        Placed { position: p, normal: s.normal() }
                    })
                    .collect()
            }
        }
    }

    /// The solid parts of the limb (or the poking finger) at time `t`, in the limb frame,
    /// that can block a camera's view of a marker.
    pub fn occluders(&self, extent: &Extent, t: f64) -> Vec<Capsule> {
        let reach = 250.0;
        match (self, extent.radius) {
            (Deformation::Bend { flexion, deviation, region, center, hinge, fold, .. }, Some(r)) => {
                let b = Bend::new(flexion.value(t), deviation.value(t), *region, *center, *hinge);
                bent_limb(&b, *fold, extent, r, reach)
            }
            (Deformation::Bulge { elbow: Some(e), .. }, Some(r)) => {
                let (b, _) = e.bend(e.flexion.value(t));
                bent_limb(&b, e.fold, extent, r, reach)
            }
            (Deformation::Twist { angle, wrist: Some(w), .. }, Some(r)) => {
                let (b, _) = w.bend_toward(w.flexion.value(t), angle.value(t).to_radians());
                bent_limb(&b, w.fold, extent, r, reach)
            }
            (Deformation::Poke { events, radius }, _) => match active_poke(events, t) {
                Some((e, d)) => {
                    let finger = 9.0_f64.min(*radius);
                    let tip = [e.center[0], e.center[1], -d + finger + 1.0];
                    vec![Capsule { a: tip, b: add(tip, [0.0, -60.0, 140.0]), radius: finger }]
                }
                None => vec![],
            },
            (_, Some(r)) => {
                vec![Capsule {
                    a: [0.0, 0.0, extent.z_min - reach],
                    b: [0.0, 0.0, extent.z_max + reach],
                    radius: r - 1.0,
                }]
            }
            (_, None) => vec![],
        }
    }
}

/// The occluders of a limb bent by `b`: the straight part before the joint, the joint in
/// six pieces, the bent part after it, and past 90° the tissue closing over the crease.
fn bent_limb(b: &Bend, fold: f64, extent: &Extent, r: f64, reach: f64) -> Vec<Capsule> {
    let mut caps = Vec::new();
    // Beyond 90° the soft tissue of the two segments closes over the crease and
    // buries the skin there (assumption; its size grows with the fold and angle).
    let closing = ((b.angle.to_degrees() - 90.0) / 50.0).clamp(0.0, 1.0);
    if fold > 0.0 && closing > 0.0 {
        let alpha = 0.5 * b.angle;
        let crease = add(b.axis(0.5 * b.region), scale(b.section_normal(alpha), r));
        let half = scale(b.v, 0.8 * r);
        caps.push(Capsule { a: add(crease, half), b: sub(crease, half), radius: 4.0 * fold * closing });
    }
    let r = r - 1.0;
    caps.push(Capsule { a: [0.0, 0.0, extent.z_min - reach], b: [0.0, 0.0, b.z0], radius: r });
    let pieces = 6;
    let mut prev = b.axis(0.0);
    for k in 1..=pieces {
        let next = b.axis(b.region * k as f64 / pieces as f64);
        caps.push(Capsule { a: prev, b: next, radius: r });
        prev = next;
    }
    let far = b.axis(b.region + (extent.z_max - b.z0 - b.region).max(0.0) + reach);
    caps.push(Capsule { a: prev, b: far, radius: r });
    caps
}

fn active_poke(events: &[PokeEvent], t: f64) -> Option<(PokeEvent, f64)> {
    let i = events.partition_point(|e| e.start <= t).checked_sub(1)?;
    let e = events[i];
    (t < e.end).then(|| {
        let u = (t - e.start) / (e.end - e.start);
        (e, e.depth * (PI * u).sin().powi(2))
    })
}

fn inflate(seat: Seat, k: f64, profile: f64) -> Placed {
    let Seat::Limb { theta, z, radius } = seat else {
        return Placed { position: seat.position(), normal: seat.normal() };
    };
    let h = 2.0 * z / profile;
    let p = (1.0 - h * h).max(0.0);
    let dp = if p > 0.0 { -8.0 * z / (profile * profile) } else { 0.0 };
    let rho = radius * (1.0 + (k - 1.0) * p);
    let axial = 1.0 + 0.1 * (k - 1.0);
    let drho_dz = radius * (k - 1.0) * dp / axial;
    let (s, c) = theta.sin_cos();
    Placed { position: [rho * c, rho * s, z * axial], normal: normalize([c, s, -drho_dz]) }
}

/// The seat moved by a bulge of height `h`: pushed out radially under the belly, the skin
/// shortened along the arm by up to 4 %.
fn bulge(seat: Seat, h: f64, width: f64, length: f64, max: f64) -> Seat {
    let Seat::Limb { theta, z, radius } = seat else { return seat };
    let dtheta = (theta + PI).rem_euclid(2.0 * PI) - PI;
    let along = if z.abs() < 0.5 * length { (PI * z / length).cos().powi(2) } else { 0.0 };
    let rho = radius + h * (-(dtheta / width).powi(2)).exp() * along;
    let shorten = 1.0 - 0.04 * if max > 0.0 { h / max } else { 0.0 };
    Seat::Limb { theta, z: z * shorten, radius: rho }
}

/// A seat placed where it is, with its own normal.
fn placed(seat: Seat) -> Placed {
    Placed { position: seat.position(), normal: seat.normal() }
}

/// A bend of the limb into a circular arc over `[z0, z0 + region]`, toward `u`, about a
/// hinge line `hinge` mm from the axis toward the inside of the bend.
struct Bend {
    angle: f64,
    u: V3,
    v: V3,
    z0: f64,
    region: f64,
    kappa: f64,
    hinge: f64,
}

impl Bend {
    fn new(flexion_deg: f64, deviation_deg: f64, region: f64, center: f64, hinge: f64) -> Bend {
        let b = [flexion_deg.to_radians(), deviation_deg.to_radians(), 0.0];
        let angle = b[0].hypot(b[1]);
        let u = if angle > 1e-12 { scale(b, 1.0 / angle) } else { [1.0, 0.0, 0.0] };
        let region = region.max(1e-6);
        Bend { angle, u, v: [-u[1], u[0], 0.0], z0: center - 0.5 * region, region, kappa: angle / region, hinge }
    }

    /// The bent limb axis at arc length `sigma` along the hinge line.
    fn axis(&self, sigma: f64) -> V3 {
        let alpha = self.kappa * sigma.clamp(0.0, self.region);
        add(self.centerline(sigma), scale(self.section_normal(alpha), -self.hinge))
    }

    /// The bent hinge line at arc length `sigma` from the region's start (continuing
    /// straight past its end).
    fn centerline(&self, sigma: f64) -> V3 {
        let inside = sigma.clamp(0.0, self.region);
        let alpha = self.kappa * inside;
        let base = if self.kappa > 1e-12 {
            add(
                scale(self.u, self.hinge + (1.0 - alpha.cos()) / self.kappa),
                [0.0, 0.0, self.z0 + alpha.sin() / self.kappa],
            )
        } else {
            add(scale(self.u, self.hinge), [0.0, 0.0, self.z0 + inside])
        };
        add(base, scale(self.tangent(alpha), sigma - inside))
    }

    fn tangent(&self, alpha: f64) -> V3 {
        add([0.0, 0.0, alpha.cos()], scale(self.u, alpha.sin()))
    }

    fn section_normal(&self, alpha: f64) -> V3 {
        add(scale(self.u, alpha.cos()), [0.0, 0.0, -alpha.sin()])
    }

    fn apply(&self, seat: Seat, fold: f64, swell: f64) -> Placed {
        let Seat::Limb { theta, z, radius } = seat else {
            return Placed { position: seat.position(), normal: seat.normal() };
        };
        let s = z - self.z0;
        let distal = ((s - 0.5 * self.region) / (0.5 * self.region)).clamp(0.0, 1.0);
        let rho = radius * (1.0 + swell * distal * distal * (3.0 - 2.0 * distal));
        let (sn, cs) = theta.sin_cos();
        let n0 = [cs, sn, 0.0];
        let (d, w) = (rho * dot(n0, self.u), rho * dot(n0, self.v));
        let sigma = s.clamp(0.0, self.region);
        let alpha = self.kappa * sigma;
        let nrm = self.section_normal(alpha);
        let on_axis = self.centerline(s);
        let mut p = add(add(on_axis, scale(nrm, d - self.hinge)), scale(self.v, w));
        let normal = add(scale(nrm, d / rho), scale(self.v, w / rho));
        // The skin folds outward on the inside of the bend, most at the joint's middle.
        if fold > 0.0 && d > 0.0 && (0.0..=self.region).contains(&s) {
            let h = fold * (d / rho).powi(2) * (PI * s / self.region).sin().powi(2);
            p = add(p, scale(normal, h));
        }
        Placed { position: p, normal }
    }
}
