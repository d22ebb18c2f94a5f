//! A grid of small line plots sharing an x axis: every marker's x, y and z over a take.

use plotters::prelude::*;

use crate::{Rgb, Why};

/// The curve in one cell of the grid; `None` values break it.
#[derive(Clone, Debug)]
pub struct Trace {
    /// One value per x step; each drawn in `colour` when `.1` is false and `alt` when true.
    pub values: Vec<Option<(f64, bool)>>,
    /// The colour of ordinary values.
    pub colour: Rgb,
    /// The colour of the values flagged true (filled ones, for the labeler).
    pub alt: Rgb,
}

/// A grid with one row per `row_labels` entry and one column per `col_labels` entry;
/// `cells[row][col]` is drawn with its own y range (written in its corner).
pub fn small_multiples(
    title: &str,
    row_labels: &[String],
    col_labels: &[String],
    cells: &[Vec<Trace>],
) -> Result<String, crate::ChartError> {
    let (cell_w, cell_h, left, top) = (320.0, 46.0, 60.0, 40.0);
    let w = left + cell_w * col_labels.len() as f64;
    let h = top + 10.0 + cell_h * row_labels.len() as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w as u32, h as u32)).into_drawing_area();
        root.fill(&WHITE).of(title)?;
        root.draw(&Text::new(title.to_string(), (10, 8), ("sans-serif", 13).into_font())).of(title)?;
        let small = ("sans-serif", 11).into_font();
        for (c, label) in col_labels.iter().enumerate() {
            let pos = ((left + cell_w * c as f64 + cell_w / 2.0) as i32, 24);
            root.draw(&Text::new(label.clone(), pos, small.clone())).of(title)?;
        }
        for (r, label) in row_labels.iter().enumerate() {
            let y0 = top + cell_h * r as f64;
            root.draw(&Text::new(label.clone(), (10, (y0 + cell_h / 2.0 - 6.0) as i32), small.clone())).of(title)?;
            for (c, trace) in cells.get(r).into_iter().flatten().enumerate().take(col_labels.len()) {
                let x0 = left + cell_w * c as f64;
                cell(&root, trace, [x0, y0, cell_w - 8.0, cell_h - 6.0]).of(title)?;
            }
        }
        root.present().of(title)?;
    }
    Ok(svg)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn cell(root: &Area<'_>, trace: &Trace, [x0, y0, w, h]: [f64; 4]) -> Result<(), String> {
    let frame = [(x0 as i32, y0 as i32), ((x0 + w) as i32, (y0 + h) as i32)];
    root.draw(&Rectangle::new(frame, Rgb(0xcc, 0xcc, 0xcc).plotters())).why()?;
    let (lo, hi) =
        trace.values.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), &(v, _)| (l.min(v), u.max(v)));
    if !lo.is_finite() {
        return Ok(());
    }
    let span = (hi - lo).max(1.0);
    let n = trace.values.len().max(2);
    let at = |i: usize, v: f64| {
        ((x0 + w * i as f64 / (n - 1) as f64) as i32, (y0 + (h - 2.0) * (1.0 - (v - lo) / span) + 1.0) as i32)
    };
    for flagged in [false, true] {
        let colour = if flagged { trace.alt } else { trace.colour }.plotters();
        let mut run: Vec<(i32, i32)> = Vec::new();
        let flush = |run: &mut Vec<(i32, i32)>| -> Result<(), String> {
            if run.len() > 1 {
                root.draw(&PathElement::new(std::mem::take(run), colour.stroke_width(1))).why()?;
            }
            run.clear();
            Ok(())
        };
        for (i, v) in trace.values.iter().enumerate() {
            match v {
                Some((v, f)) if *f == flagged => run.push(at(i, *v)),
                _ => flush(&mut run)?,
            }
        }
        flush(&mut run)?;
    }
    let range = Text::new(format!("{lo:.0}..{hi:.0}"), ((x0 + 2.0) as i32, (y0 + 1.0) as i32), ("sans-serif", 9));
    root.draw(&range).why()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gap_breaks_the_curve_and_flagged_values_get_their_own() {
        let values = vec![Some((1.0, false)), Some((2.0, false)), None, Some((3.0, false)), Some((2.5, false))];
        let flagged = vec![Some((1.0, false)), Some((2.0, true)), Some((3.0, true)), Some((2.5, false))];
        let t = |values| Trace { values, colour: Rgb(10, 20, 30), alt: Rgb(170, 170, 170) };
        let svg =
            small_multiples("m", &["m0".into()], &["x".into(), "y".into()], &[vec![t(values), t(flagged)]]).unwrap();
        assert_eq!(svg.matches("<polyline").count(), 2 + 1, "two runs in x, one flagged run in y");
        assert!(svg.contains("1..3"));
    }
}
