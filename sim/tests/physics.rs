//! Sensor physics against known answers: paper eq. 7 against plate capacitors of the
//! deformed elements, resistance bias and spikes.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use stretchcap_sensor::physics::plate_capacitance_pf;
use stretchcap_sim::SensorPhysics;
use stretchcap_sim::scenario::spec::SensorSpec;

/// Under uniform stretch by area ratio λ with the volume conserved (thickness d0/λ), each
/// cell is a plate capacitor of area λ·A0: eq. 7 must give exactly that.
#[test]
fn eq7_matches_a_plate_capacitor_under_uniform_stretch() {
    let (_, layout, mesh) = common::load("poke");
    let spec = SensorSpec::default();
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
    let physics = SensorPhysics::new(&layout, &s.spec.sensor, 10.0, 1);
    let pose = s.pose(6.0);
    let model = physics.model_pf(&s.mesh.cell_capacitance_ratios(&pose.vertices));
    let rest = s.mesh.areas_3d(&s.mesh.rest);
    let now = s.mesh.areas_3d(&pose.vertices);
    let spec = &s.spec.sensor;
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
    let biased = SensorPhysics::new(&layout, &SensorSpec { resistance_bias: 0.12, ..SensorSpec::default() }, 1.0, 1);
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
    // Mean relative error on the strings take, the paper's 7.7 % figure.
    let (s, _) = common::scenario("strings", 2, 60.0);
    let physics = SensorPhysics::new(&layout, &s.spec.sensor, 60.0, 2);
    let mut sum = 0.0;
    let mut n = 0.0;
    for k in 0..120 {
        let r = s.mesh.cell_capacitance_ratios(&s.pose(k as f64 * 0.5).vertices);
        let (m, seen) = (physics.model_pf(&r), physics.seen_pf(&r, 0.0));
        for c in 0..m.len() {
            sum += (seen[c] - m[c]).abs() / m[c];
            n += 1.0;
        }
    }
    let mean = sum / n;
    eprintln!("strings: mean relative capacitance error from electrode resistance {:.2} %", 100.0 * mean);
    assert!((0.05..0.10).contains(&mean), "mean relative error {mean} should be near the paper's 7.7 %");
}

#[test]
fn body_contact_spikes_add_capacitance_only_while_they_last() {
    let (_, layout, _) = common::load("elbow");
    let spec = SensorSpec { spikes_per_min: 30.0, ..SensorSpec::default() };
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
