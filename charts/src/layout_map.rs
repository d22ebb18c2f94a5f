//! A sensor's flat layout with a value at each marker: the outline, every cell, and each
//! marker as a dot coloured and labelled by its value (per-marker error).

use plotters::prelude::*;

use crate::{Rgb, Why, span_of};

/// What [`layout_values`] draws, in the layout's flat plane (mm).
#[derive(Clone, Debug, Default)]
pub struct LayoutValues {
    /// The sheet's outline.
    pub outline: Vec<(f64, f64)>,
    /// Each cell's polygon.
    pub cells: Vec<Vec<(f64, f64)>>,
    /// Each marker's place, its label and its value (`None`: never measured).
    pub markers: Vec<((f64, f64), String, Option<f64>)>,
    /// What the values are, with their unit (for the colour key).
    pub value_name: String,
}

/// White (0) to dark red (the largest value) for a value.
fn heat(v: f64, max: f64) -> Rgb {
    let u = if max > 0.0 { (v / max).clamp(0.0, 1.0) } else { 0.0 };
    Rgb(255 - (u * 75.0) as u8, (255.0 * (1.0 - u)) as u8, (255.0 * (1.0 - u)) as u8)
}

/// A 1000 x 560 picture of `layout` titled `title`.
pub fn layout_values(title: &str, layout: &LayoutValues) -> Result<String, crate::ChartError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 560)).into_drawing_area();
        root.fill(&WHITE).of(title)?;
        root.draw(&Text::new(title.to_string(), (10, 8), ("sans-serif", 14).into_font())).of(title)?;
        let all = || layout.outline.iter().chain(layout.cells.iter().flatten());
        let (lx, hx) = span_of(all().map(|p| p.0));
        let (ly, hy) = span_of(all().map(|p| p.1));
        let (x0, y0, w, h) = (20.0, 40.0, 960.0, 470.0);
        let s = (w / (hx - lx)).min(h / (hy - ly));
        let to = |p: (f64, f64)| ((x0 + (p.0 - lx) * s) as i32, (y0 + h - (p.1 - ly) * s) as i32);
        let grey = Rgb(0xbb, 0xbb, 0xbb).plotters();
        let outline: Vec<(i32, i32)> = layout.outline.iter().map(|&p| to(p)).collect();
        root.draw(&PathElement::new(outline, grey.stroke_width(2))).of(title)?;
        for cell in &layout.cells {
            let mut ring: Vec<(i32, i32)> = cell.iter().map(|&p| to(p)).collect();
            if let Some(&first) = ring.first() {
                ring.push(first);
            }
            root.draw(&PathElement::new(ring, grey.mix(0.6).stroke_width(1))).why().of(title)?;
        }
        let max = layout.markers.iter().filter_map(|m| m.2).fold(0.0, f64::max);
        let small = ("sans-serif", 11).into_font();
        for (p, label, value) in &layout.markers {
            let at = to(*p);
            let (fill, text) = match value {
                Some(v) => (heat(*v, max), format!("{label} {v:.1}")),
                None => (Rgb(0xee, 0xee, 0xee), format!("{label} -")),
            };
            root.draw(&Circle::new(at, 9, fill.plotters().filled())).of(title)?;
            root.draw(&Circle::new(at, 9, Rgb(0x33, 0x33, 0x33).plotters().stroke_width(1))).of(title)?;
            root.draw(&Text::new(text, (at.0 + 11, at.1 - 6), small.clone())).of(title)?;
        }
        let key = format!("dots: {}, white 0 to dark red {max:.1}; grey: cells and outline", layout.value_name);
        root.draw(&Text::new(key, (20, 535), small)).of(title)?;
        root.present().of(title)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_marker_is_drawn_with_its_value() {
        let layout = LayoutValues {
            outline: vec![(0.0, 0.0), (10.0, 0.0), (10.0, 5.0), (0.0, 5.0), (0.0, 0.0)],
            cells: vec![vec![(1.0, 1.0), (2.0, 1.0), (2.0, 2.0)]],
            markers: vec![((1.5, 1.5), "m0".into(), Some(2.25)), ((8.0, 3.0), "m1".into(), None)],
            value_name: "MLP mean error (mm)".into(),
        };
        let svg = layout_values("errors", &layout).unwrap();
        assert_eq!(svg.matches("<circle").count(), 4, "a fill and a ring per marker");
        for text in ["m0 2.2", "m1 -", "MLP mean error (mm)"] {
            assert!(svg.contains(text), "{text} missing");
        }
    }
}
