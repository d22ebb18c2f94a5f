//! Sensor physics against known answers: paper eq. 7 against plate capacitors of the
//! deformed elements, and each departure from it (fabrication spread, fringing, electrode
//! resistance, drift, spikes); the paper's 7.7 % model error on the strings take.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use stretchcap_sensor::physics::plate_capacitance_pf;
use stretchcap_sim::scenario::spec::SensorSpec;
use stretchcap_sim::sensor_physics::{PAPER_RESISTANCE_BIAS, palmer_factor};
use stretchcap_sim::{SensorPhysics, World, WorldParams};

/// Under uniform stretch by area ratio λ with the volume conserved (thickness d0/λ), each
/// cell is a plate capacitor of area λ·A0: eq. 7 must give exactly that.
#[test]
fn eq7_matches_a_plate_capacitor_under_uniform_stretch() {
    let (_, layout, mesh) = common::load("poke");
    let spec = SensorSpec::ideal();
    let physics = SensorPhysics::new(&layout, &spec, 1.0, 1);
    for lambda in [1.0, 1.2, 1.5, 2.0] {
        let s = f64::sqrt(lambda);
        let stretched: Vec<[f64; 3]> = mesh.rest.iter().map(|p| [p[0] * s, p[1] * s, p[2]]).collect();
        let model = physics.model_pf(&mesh.cell_capacitance_ratios(&stretched));
        for (c, cell) in layout.cells.iter().enumerate() {
            let direct = plate_capacitance_pf(cell.area_mm2 * lambda, spec.epsilon_r, spec.dielectric_mm / lambda);
            assert!((model[c] - direct).abs() < 1e-9 * direct, "cell {c} at λ={lambda}: {} vs {direct}", model[c]);
        }
    }
}

/// Under non-uniform stretch, eq. 7 is the sum of the elements' plate capacitors, each
/// thinned by its own area ratio.
#[test]
fn eq7_is_the_sum_of_element_capacitors_under_nonuniform_stretch() {
    let (s, layout) = common::scenario("strings", 4, 10.0);
    let spec = &SensorSpec::ideal();
    let physics = SensorPhysics::new(&layout, spec, 10.0, 1);
    let pose = s.pose(6.0);
    let model = physics.model_pf(&s.mesh.cell_capacitance_ratios(&pose.vertices));
    let rest = s.mesh.areas_3d(&s.mesh.rest);
    let now = s.mesh.areas_3d(&pose.vertices);
    let mut moved = 0;
    for (c, tris) in s.mesh.cell_triangles.iter().enumerate() {
        // Element rest capacitance ∝ its area (paper: C⁰_i = C⁰_j A⁰_i / A⁰_j), scaled so the
        // cell's elements add up to the layout's cell capacitance.
        let mesh_area: f64 = tris.iter().map(|&t| rest[t as usize]).sum();
        let scale = layout.cells[c].area_mm2 / mesh_area;
        let direct: f64 = tris
            .iter()
            .map(|&t| {
                let (a0, a) = (rest[t as usize] * scale, now[t as usize] * scale);
                plate_capacitance_pf(a, spec.epsilon_r, spec.dielectric_mm * a0 / a)
            })
            .sum();
        assert!((model[c] - direct).abs() < 1e-9 * direct, "cell {c}: {} vs {direct}", model[c]);
        moved += usize::from((model[c] / physics.rest_pf()[c] - 1.0).abs() > 0.01);
    }
    assert!(moved > 0, "the strings scenario stretched no cell at t = 6 s");
}

#[test]
fn resistance_bias_lowers_far_cells_more_and_grows_with_stretch() {
    let (_, layout, _) = common::load("strings");
    let biased = SensorPhysics::new(&layout, &SensorSpec { resistance_bias: 0.12, ..SensorSpec::ideal() }, 1.0, 1);
    let ones = vec![1.0; layout.cells.len()];
    let twos = vec![2.0; layout.cells.len()];
    let at_rest = biased.seen_pf(&ones, 0.0);
    let stretched = biased.seen_pf(&twos, 0.0);
    let loss = |seen: &[f64], r: f64| -> Vec<f64> {
        seen.iter().zip(biased.rest_pf()).map(|(s, c0)| 1.0 - s / (c0 * r)).collect()
    };
    let (l1, l2) = (loss(&at_rest, 1.0), loss(&stretched, 2.0));
    for c in 0..l1.len() {
        assert!(l1[c] > 0.0 && l1[c] <= 0.12 + 1e-12, "cell {c}: loss {}", l1[c]);
        assert!(l2[c] > l1[c], "cell {c}: stretch must raise the electrode loss");
    }
    let spread = l1.iter().cloned().fold(0.0, f64::max) - l1.iter().cloned().fold(1.0, f64::min);
    assert!(spread > 0.01, "cells far from the pads lose more: spread {spread}");
}

#[test]
fn body_contact_spikes_add_capacitance_only_while_they_last() {
    let (_, layout, _) = common::load("elbow");
    let spec = SensorSpec { spikes_per_min: 30.0, ..SensorSpec::ideal() };
    let p = SensorPhysics::new(&layout, &spec, 60.0, 9);
    assert!(p.spikes().len() > 10, "{} spikes in a minute at 30/min", p.spikes().len());
    let ones = vec![1.0; layout.cells.len()];
    let s = &p.spikes()[0];
    let during = p.seen_pf(&ones, 0.5 * (s.start_s + s.end_s));
    let after = p.seen_pf(&ones, s.end_s + 1e-6);
    for &c in &s.cells {
        assert!(
            during[c] > after[c] + 0.4 * spec.spike_pf - 1e-9
                || p.spikes().iter().any(|o| o != s && o.start_s <= s.end_s + 1e-6 && s.end_s < o.end_s)
        );
    }
    assert_eq!(p, SensorPhysics::new(&layout, &spec, 60.0, 9), "seeded");
}

#[test]
fn palmer_factor_matches_the_formula_and_fades_as_plates_widen() {
    // Side 10 mm, gap 0.2 mm: (1 + 0.2/(10π) · (1 + ln(2π · 50)))² = 1.0429712² = 1.087789.
    let k = palmer_factor(10.0, 0.2);
    assert!((k - 1.087789).abs() < 1e-6, "{k}");
    assert!(palmer_factor(20.0, 0.1) < k && k < palmer_factor(5.0, 0.4));
    assert!((PAPER_RESISTANCE_BIAS - 100.0 / 564.0).abs() < 1e-12);
}

#[test]
fn fringing_makes_a_stretched_cell_read_below_eq7_and_a_compressed_one_above() {
    let (_, layout, _) = common::load("elbow");
    let spec = SensorSpec { fringing: true, ..SensorSpec::ideal() };
    let p = SensorPhysics::new(&layout, &spec, 1.0, 1);
    let n = layout.cells.len();
    for (r, above) in [(2.0, false), (0.6, true)] {
        let seen = p.seen_pf(&vec![r; n], 0.0);
        for (c, (s, c0)) in seen.iter().zip(p.rest_pf()).enumerate() {
            let ratio = s / (c0 * r);
            assert!((ratio > 1.0) == above && (ratio - 1.0).abs() < 0.1, "cell {c} at r = {r}: {ratio}");
        }
    }
    let rest = p.seen_pf(&vec![1.0; n], 0.0);
    assert!(rest.iter().zip(p.rest_pf()).all(|(a, b)| (a - b).abs() < 1e-9), "at rest the reading is C0");
}

#[test]
fn fabrication_spreads_the_rest_capacitance_by_its_sigma() {
    let (_, layout, _) = common::load("biceps");
    let ideal = SensorPhysics::new(&layout, &SensorSpec::ideal(), 1.0, 3);
    let spread = SensorPhysics::new(&layout, &SensorSpec { c0_spread: 0.05, ..SensorSpec::ideal() }, 1.0, 3);
    let rel: Vec<f64> = spread.rest_pf().iter().zip(ideal.rest_pf()).map(|(a, b)| a / b - 1.0).collect();
    let mean = rel.iter().sum::<f64>() / rel.len() as f64;
    let sd = (rel.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / rel.len() as f64).sqrt();
    assert!(mean.abs() < 0.015 && (0.035..0.065).contains(&sd), "{} cells: mean {mean}, σ {sd}", rel.len());
}

#[test]
fn drift_starts_at_zero_stays_bounded_and_moves() {
    let (_, layout, _) = common::load("elbow");
    let spec = SensorSpec { drift: 0.02, ..SensorSpec::ideal() };
    let p = SensorPhysics::new(&layout, &spec, 600.0, 4);
    let n = layout.cells.len();
    let ones = vec![1.0; n];
    let rel = |t: f64| -> Vec<f64> { p.seen_pf(&ones, t).iter().zip(p.rest_pf()).map(|(a, b)| a / b - 1.0).collect() };
    assert!(rel(0.0).iter().all(|x| x.abs() < 1e-12));
    let mut largest: f64 = 0.0;
    for k in 1..600 {
        for x in rel(k as f64) {
            assert!(x.abs() <= 0.03 + 1e-12, "drift {x} beyond ±1.5 · 0.02");
            largest = largest.max(x.abs());
        }
    }
    assert!(largest > 0.01, "the baseline barely drifted: {largest}");
    assert_eq!(p, SensorPhysics::new(&layout, &spec, 600.0, 4), "seeded");
}

/// The paper's figure, measured as the paper measured it: the strings take through the board
/// emulator, each round solved by least squares, `C/C0` against eq. 7's ratio of the true
/// areas, `C0` from the first (rest) round.
#[test]
fn the_strings_take_shows_the_papers_model_error() {
    let (s, layout) = common::scenario("strings", 2, 60.0);
    let world = World::new(s, &layout, WorldParams::default(), 2);
    let rest_pf = world.physics().rest_pf().to_vec();
    let (solved, truths) = common::solved_rounds(world, &layout);
    let measured: Vec<Vec<f64>> = solved.into_iter().map(|(_, cells)| cells).collect();
    let model: Vec<Vec<f64>> =
        truths.iter().map(|r| r.model_pf.iter().zip(&rest_pf).map(|(m, c0)| m / c0).collect()).collect();
    assert_eq!(measured.len(), model.len());
    let e = stretchcap_sim::checks::capacitance_ratio_error(&measured, &model, 0).unwrap();
    eprintln!(
        "strings: the paper's metric (C/C0 against eq. 7's (A/A0)² per cell) over {} rounds: {:.2} %",
        measured.len(),
        100.0 * e
    );
    assert!((0.057..=0.097).contains(&e), "{:.2} %, the paper measured 7.7 % ± 2 %", 100.0 * e);
}
