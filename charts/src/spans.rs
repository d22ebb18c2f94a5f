//! Rows of spans over a shared x axis: the labeler's track pieces before and after labeling.

use plotters::prelude::*;

use crate::{Rgb, Why};

/// One bar: `first..last` on the x axis, in row `row`.
#[derive(Clone, Copy, Debug)]
pub struct Span {
    /// The row, from the top.
    pub row: usize,
    /// Where it starts.
    pub first: f64,
    /// Where it ends (exclusive).
    pub last: f64,
    /// Its fill.
    pub colour: Rgb,
}

/// `rows` rows over `0..x_max`, each `row_height` pixels, with `row_labels` in a left margin
/// when given (one per row).
pub fn span_rows(
    title: &str,
    rows: usize,
    row_height: f64,
    row_labels: &[String],
    x_max: f64,
    spans: &[Span],
) -> Result<String, crate::ChartError> {
    let (w, top, bottom) = (1000u32, 30u32, 20u32);
    let left = if row_labels.is_empty() { 10 } else { 60 };
    let h = top + (row_height * rows as f64).ceil() as u32 + bottom;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).of(title)?;
        let font = ("sans-serif", 13).into_font();
        root.draw(&Text::new(title.to_string(), (10, 10), font)).of(title)?;
        let x = |v: f64| left as f64 + f64::from(w - left - 10) * v / x_max.max(1e-9);
        let y = |row: usize| f64::from(top) + row_height * row as f64;
        for (row, label) in row_labels.iter().enumerate() {
            let pos = (10, (y(row) + row_height * 0.2) as i32);
            root.draw(&Text::new(label.clone(), pos, ("sans-serif", 11).into_font())).of(title)?;
        }
        let inset = if row_height > 6.0 { 2.0 } else { row_height * 0.1 };
        for s in spans {
            let (a, b) = (x(s.first), x(s.last).max(x(s.first) + 0.5));
            let corners = [(a as i32, (y(s.row) + inset) as i32), (b.ceil() as i32, (y(s.row + 1) - inset) as i32)];
            root.draw(&Rectangle::new(corners, s.colour.plotters().filled())).of(title)?;
        }
        root.present().of(title)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_span_is_a_filled_rectangle() {
        let spans = [
            Span { row: 0, first: 0.0, last: 50.0, colour: Rgb(255, 0, 0) },
            Span { row: 1, first: 50.0, last: 100.0, colour: Rgb(0, 0, 255) },
        ];
        let svg = span_rows("bars", 2, 18.0, &["m0".into(), "out".into()], 100.0, &spans).unwrap();
        assert_eq!(svg.matches("<rect").count(), 1 + 2, "the background and two bars");
        assert!(svg.contains("bars") && svg.contains("out"));
    }
}
