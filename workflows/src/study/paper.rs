//! The paper's figures the studies are read against (Glauser et al., Sec. 6 and Tables 2–3).

/// One of the paper's captures: its session lengths, frame counts and MLP errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperCapture {
    /// Our scenario's name.
    pub scenario: &'static str,
    /// Training session length, s.
    pub train_s: f64,
    /// Test session length, s.
    pub test_s: f64,
    /// Training frames the paper reports.
    pub train_frames: usize,
    /// Test frames the paper reports.
    pub test_frames: usize,
    /// The MLP's mean marker error, mm.
    pub mean_mm: f64,
    /// The MLP's largest marker error, mm.
    pub max_mm: f64,
}

/// Sec. 6: balloon "a 5-minute session (2451 frames) ... an additional 1:40 min sequence
/// (946 frames) ... 2.75 mm on average, with a maximum of 12.85 mm"; biceps "a 6-minute
/// training session (2305 frames) and an additional 2 min test sequence (1224 frames) ...
/// 3.85 mm, with a maximum of 25.81 mm"; elbow "12 minutes of training data (5369 frames)
/// and a 2-minute test sequence (1329 frames) ... 3.46 mm and max error is 30.82 mm"; wrist
/// "a 15-minute session (8799 frames), and tested on a 2:45 minutes session (1774 frames)
/// ... a mean of 3.51 mm and max error of 27.22 mm"; forearm "a 8-minute session (1846
/// frames), and evaluated on a 2 minutes session (1320 frames) ... a mean error of 4.02 mm
/// and max error of 38.53 mm".
pub const CAPTURES: [PaperCapture; 5] = [
    PaperCapture {
        scenario: "balloon",
        train_s: 300.0,
        test_s: 100.0,
        train_frames: 2451,
        test_frames: 946,
        mean_mm: 2.75,
        max_mm: 12.85,
    },
    PaperCapture {
        scenario: "biceps",
        train_s: 360.0,
        test_s: 120.0,
        train_frames: 2305,
        test_frames: 1224,
        mean_mm: 3.85,
        max_mm: 25.81,
    },
    PaperCapture {
        scenario: "elbow",
        train_s: 720.0,
        test_s: 120.0,
        train_frames: 5369,
        test_frames: 1329,
        mean_mm: 3.46,
        max_mm: 30.82,
    },
    PaperCapture {
        scenario: "wrist",
        train_s: 900.0,
        test_s: 165.0,
        train_frames: 8799,
        test_frames: 1774,
        mean_mm: 3.51,
        max_mm: 27.22,
    },
    PaperCapture {
        scenario: "forearm",
        train_s: 480.0,
        test_s: 120.0,
        train_frames: 1846,
        test_frames: 1320,
        mean_mm: 4.02,
        max_mm: 38.53,
    },
];

/// The paper's capture behind `scenario`, if it has one.
pub fn capture(scenario: &str) -> Option<&'static PaperCapture> {
    CAPTURES.iter().find(|c| c.scenario == scenario)
}

/// Sec. 6, real-time reconstruction: the wrist "in-session mean error is 4.06 mm (max:
/// 38.28 mm) while the out-of-session mean error is 6.80 mm (max: 47.22 mm)", a 2-minute
/// test sequence.
pub const SESSIONS: [(&str, f64, f64); 2] = [("in-session", 4.06, 38.28), ("out-of-session", 6.80, 47.22)];

/// One row of Table 3: rounds kept where the angle is below `gamma` or above `beta`
/// (`None`: α_min or α_max, no limit), and what the paper measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InterpolationRow {
    /// γ, degrees.
    pub gamma: Option<f64>,
    /// β, degrees.
    pub beta: Option<f64>,
    /// Training frames kept.
    pub frames: usize,
    /// Mean marker error, mm.
    pub mean_mm: f64,
    /// Largest marker error, mm.
    pub max_mm: f64,
}

const fn row(gamma: Option<f64>, beta: Option<f64>, frames: usize, mean_mm: f64, max_mm: f64) -> InterpolationRow {
    InterpolationRow { gamma, beta, frames, mean_mm, max_mm }
}

/// Table 3, every row.
#[allow(clippy::approx_constant)] // 3.14 is the paper's mean error in mm, not π
pub const INTERPOLATION: [InterpolationRow; 10] = [
    row(None, None, 8799, 3.51, 27.22),
    row(Some(60.0), None, 8668, 3.14, 28.40),
    row(Some(40.0), None, 7335, 3.40, 49.20),
    row(Some(30.0), None, 5777, 4.07, 50.55),
    row(Some(20.0), None, 3229, 6.59, 76.96),
    row(Some(20.0), Some(30.0), 6251, 3.35, 26.45),
    row(Some(20.0), Some(40.0), 4693, 3.89, 31.31),
    row(None, Some(20.0), 5570, 3.41, 35.76),
    row(None, Some(30.0), 3022, 4.67, 47.76),
    row(None, Some(40.0), 1464, 7.38, 52.50),
];
