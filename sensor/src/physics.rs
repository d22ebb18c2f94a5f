//! Capacitance physics: the NE555 readout, parasitic subtraction, and area from capacitance.

/// The electric constant ε₀ in F/m.
pub const EPSILON_0: f64 = 8.854_187_812_8e-12;

/// The NE555 astable's charging resistors, in ohms. The paper (Appendix B) used
/// R1 = 470 kΩ and R2 = 47 kΩ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ne555 {
    /// R1 in Ω.
    pub r1_ohm: f64,
    /// R2 in Ω.
    pub r2_ohm: f64,
}

impl Default for Ne555 {
    fn default() -> Self {
        Ne555 { r1_ohm: 470e3, r2_ohm: 47e3 }
    }
}

impl Ne555 {
    /// Capacitance (pF) from the output frequency: `C = 1 / (f · (R1 + 2 R2) · ln 2)`.
    pub fn capacitance_pf(&self, frequency_hz: f64) -> f64 {
        1e12 / (frequency_hz * (self.r1_ohm + 2.0 * self.r2_ohm) * std::f64::consts::LN_2)
    }

    /// Output frequency (Hz) for a capacitance in pF: the inverse of [`Ne555::capacitance_pf`].
    pub fn frequency_hz(&self, capacitance_pf: f64) -> f64 {
        1e12 / (capacitance_pf * (self.r1_ohm + 2.0 * self.r2_ohm) * std::f64::consts::LN_2)
    }
}

/// A measured capacitance with the circuit's parasitic capacitance (read on two unconnected
/// connector pads) subtracted.
pub fn subtract_parasitic(measured_pf: f64, parasitic_pf: f64) -> f64 {
    measured_pf - parasitic_pf
}

/// Rest capacitance (pF) of a plate capacitor of `area_mm2` with a dielectric of relative
/// permittivity `epsilon_r` and thickness `thickness_mm` (paper eq. 1).
pub fn plate_capacitance_pf(area_mm2: f64, epsilon_r: f64, thickness_mm: f64) -> f64 {
    epsilon_r * EPSILON_0 * (area_mm2 * 1e-6) / (thickness_mm * 1e-3) * 1e12
}

/// Area ratio from capacitance ratio under uniform stretch and volume conservation:
/// `A/A0 = sqrt(C/C0)` (paper eq. 4). A non-positive ratio (noise around zero) gives 0.
pub fn area_ratio(capacitance_pf: f64, rest_capacitance_pf: f64) -> f64 {
    let r = capacitance_pf / rest_capacitance_pf;
    if r > 0.0 { r.sqrt() } else { 0.0 }
}

/// Capacitance ratio `C/C0` from area ratio under uniform stretch: `(A/A0)^2` (paper eq. 3).
pub fn capacitance_ratio_uniform(area_ratio: f64) -> f64 {
    area_ratio * area_ratio
}

/// A cell's capacitance ratio `C_j / C⁰_j` from its elements' rest and current areas under
/// non-uniform stretch (paper eq. 7): `(1/A⁰_j) Σ_i A_i² / A⁰_i`.
pub fn capacitance_ratio_elements(rest_areas: &[f64], areas: &[f64]) -> f64 {
    let rest_total: f64 = rest_areas.iter().sum();
    rest_areas.iter().zip(areas).map(|(a0, a)| a * a / a0).sum::<f64>() / rest_total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ne555_round_trip() {
        let chip = Ne555::default();
        for c in [0.5, 10.0, 152.25, 4000.0] {
            let f = chip.frequency_hz(c);
            assert!((chip.capacitance_pf(f) - c).abs() < 1e-9 * c);
        }
        // 100 pF with the paper's resistors: f = 1/(100e-12 · 564e3 · ln 2) ≈ 25.58 kHz.
        assert!((chip.frequency_hz(100.0) - 25_580.0).abs() < 5.0);
    }

    #[test]
    fn eq7_reduces_to_the_square_law_under_uniform_stretch() {
        let rest = [1.0, 2.5, 0.75, 3.0];
        for s in [0.8, 1.0, 1.3, 2.0] {
            let stretched: Vec<f64> = rest.iter().map(|a| a * s).collect();
            let r = capacitance_ratio_elements(&rest, &stretched);
            assert!((r - capacitance_ratio_uniform(s)).abs() < 1e-12, "{r} vs {}", s * s);
        }
    }

    #[test]
    fn eq7_exceeds_the_uniform_estimate_when_stretch_is_uneven() {
        // Same total area as a uniform 1.5x stretch, unevenly spread: eq. 7 gives more
        // (Jensen), so the square law of the mean underestimates.
        let rest = [1.0, 1.0];
        let uneven = [1.0, 2.0];
        assert!(capacitance_ratio_elements(&rest, &uneven) > capacitance_ratio_uniform(1.5));
    }

    #[test]
    fn area_and_capacitance_ratios_invert() {
        assert!((area_ratio(capacitance_ratio_uniform(1.37) * 20.0, 20.0) - 1.37).abs() < 1e-12);
        assert_eq!(area_ratio(-1.0, 20.0), 0.0);
        assert_eq!(subtract_parasitic(12.5, 2.0), 10.5);
    }

    #[test]
    fn plate_capacitor_known_answer() {
        // 1 cm² at 1 mm with ε_r = 1: ε₀ · 1e-4 / 1e-3 = 0.8854 pF.
        assert!((plate_capacitance_pf(100.0, 1.0, 1.0) - 0.885_418_781_28).abs() < 1e-9);
    }
}
