//! Line charts with axes, a grid and a legend; y starts at 0.

use plotters::prelude::*;

use crate::{Rgb, Why, palette, span_of};

/// One line of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points, in x order; a non-finite one is a gap: the line stops there and starts again
    /// at the next finite point.
    pub points: Vec<(f64, f64)>,
}

/// A 900 x 360 chart of `series` (coloured by the palette in order).
pub fn line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<String, crate::ChartError> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let (x0, x1) = span_of(series.iter().flat_map(|s| s.points.iter().filter(finite).map(|p| p.0)));
    let y1 =
        series.iter().flat_map(|s| s.points.iter().filter(finite).map(|p| p.1)).fold(0.0, f64::max).max(1e-9) * 1.05;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 360)).into_drawing_area();
        root.fill(&WHITE).of(title)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 14))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .of(title)?;
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).light_line_style(WHITE).draw().of(title)?;
        for (i, s) in series.iter().enumerate() {
            let colour = palette(i).plotters();
            let runs: Vec<&[(f64, f64)]> = s.points.split(|p| !finite(&p)).filter(|run| !run.is_empty()).collect();
            // One line per run between gaps; the legend entry comes with the first.
            for (k, run) in runs.iter().enumerate() {
                let drawn =
                    chart.draw_series(LineSeries::new(run.iter().copied(), colour.stroke_width(1))).of(title)?;
                if k == 0 {
                    drawn
                        .label(s.label.as_str())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
                }
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(Rgb(0x99, 0x99, 0x99).plotters())
            .draw()
            .of(title)?;
        root.present().of(title)?;
    }
    Ok(svg)
}

/// A 900 x 360 chart of many unlabelled lines (one per cell), coloured around the hue
/// wheel; non-finite points are gaps. For traces too many for a legend.
pub fn many_lines(
    title: &str,
    x_label: &str,
    y_label: &str,
    lines: &[Vec<(f64, f64)>],
) -> Result<String, crate::ChartError> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let (x0, x1) = span_of(lines.iter().flat_map(|s| s.iter().filter(finite).map(|p| p.0)));
    let (y0, y1) = span_of(lines.iter().flat_map(|s| s.iter().filter(finite).map(|p| p.1)));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 360)).into_drawing_area();
        root.fill(&WHITE).of(title)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 14))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(x0..x1, y0..y1)
            .of(title)?;
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).light_line_style(WHITE).draw().of(title)?;
        for (i, line) in lines.iter().enumerate() {
            for run in line.split(|p| !finite(&p)).filter(|run| !run.is_empty()) {
                chart
                    .draw_series(LineSeries::new(run.iter().copied(), crate::hue(i).mix(0.7).stroke_width(1)))
                    .of(title)?;
            }
        }
        root.present().of(title)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_has_its_title_legend_and_one_path_per_series() {
        let s = [
            Series { label: "per frame".into(), points: vec![(0.0, 1.0), (1.0, 2.0), (2.0, f64::NAN), (3.0, 1.5)] },
            Series { label: "mean".into(), points: vec![(0.0, 1.5), (3.0, 1.5)] },
        ];
        let svg = line_chart("error", "time (s)", "mm", &s).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        for text in ["error", "time (s)", "per frame", "mean"] {
            assert!(svg.contains(text), "{text} missing");
        }
        // The first series has a gap: two runs and its legend mark.
        for (colour, n) in [("#1B9E77", 3), ("#D95F02", 2)] {
            let lines = svg.lines().filter(|l| l.starts_with("<polyline") && l.contains(colour)).count();
            assert_eq!(lines, n, "{colour}: its runs and its legend mark");
        }
    }

    #[test]
    fn many_lines_draws_one_polyline_per_run() {
        let lines = vec![vec![(0.0, 1.0), (1.0, 2.0)], vec![(0.0, 3.0), (1.0, f64::NAN), (2.0, 1.0), (3.0, 2.0)]];
        let svg = many_lines("cells", "s", "pF", &lines).unwrap();
        let drawn = svg.lines().filter(|l| l.starts_with("<polyline") && !l.contains("#000000")).count();
        assert_eq!(drawn, 3, "one per run, axes aside");
    }

    #[test]
    fn an_empty_chart_still_draws() {
        assert!(line_chart("nothing", "x", "y", &[]).unwrap().contains("nothing"));
    }
}
