//! Every chart stretchcap draws, as SVG text through plotters' SVG backend: line charts
//! (error over time) and bundles of many lines (cell traces), a layout with a value per
//! marker, span rows (the labeler's track bars), small multiples (marker traces)
//! and the scenario figure (a shaded mesh beside its cells' curves). Callers compute the
//! data; this crate only draws it.

mod colour;
mod figure;
mod layout_map;
mod line;
mod multiples;
mod spans;

pub use colour::{Rgb, hue, palette, stretch_colour};
pub use figure::{MeshPicture, scenario_figure, surface_panels};
pub use layout_map::{LayoutValues, layout_values};
pub use line::{Series, line_chart, many_lines};
pub use multiples::{Trace, small_multiples};
pub use spans::{Span, span_rows};

/// A chart that plotters could not draw.
#[derive(Debug, thiserror::Error)]
#[error("drawing the chart \"{chart}\": {message}")]
pub struct ChartError {
    /// The chart's title.
    pub chart: String,
    /// What plotters said.
    pub message: String,
}

/// Turns plotters' errors into a [`ChartError`] naming the chart.
pub(crate) trait Why<T> {
    /// The error as text, for drawing helpers.
    fn why(self) -> Result<T, String>;
    /// The error as a [`ChartError`] of `chart`.
    fn of(self, chart: &str) -> Result<T, ChartError>;
}

impl<T, E: std::fmt::Display> Why<T> for Result<T, E> {
    fn why(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
    fn of(self, chart: &str) -> Result<T, ChartError> {
        self.map_err(|e| ChartError { chart: chart.to_string(), message: e.to_string() })
    }
}

/// The range `lo..hi` of the finite values in `values`, widened when empty or flat.
pub(crate) fn span_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo - 1.0, lo + 1.0)
    }
}
