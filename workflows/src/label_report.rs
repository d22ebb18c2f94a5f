//! The pictures of `stretchcap label --report DIR`, for the paper's manual inspection: the
//! marker-label bars before and after labeling (its Fig. 11) and every marker's local x, y, z
//! over the take.

use std::fmt::Write;

use stretchcap_schemas::streams::{LabelAssignment, LabelStatus, LabeledFrame};

const PALETTE: [&str; 8] = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#1f78b4"];

fn header(svg: &mut String, w: f64, h: f64, title: &str) {
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(svg, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(svg, r#"<text x="10" y="16" font-size="13">{title}</text>"#);
}

/// Bars before labeling: one row per piece of track, over the frames where it is visible.
pub fn bars_before(rows: &[LabelAssignment], frames: u64) -> String {
    let (w, row_h) = (1000.0, 2.0_f64.max(600.0 / rows.len().max(1) as f64).min(8.0));
    let h = 40.0 + row_h * rows.len() as f64 + 20.0;
    let mut svg = String::new();
    header(
        &mut svg,
        w,
        h,
        &format!("{} track pieces as the mocap system reported them (x: frame 0–{frames})", rows.len()),
    );
    let x = |f: u64| 10.0 + (w - 20.0) * f as f64 / frames.max(1) as f64;
    for (i, r) in rows.iter().enumerate() {
        let (a, b) = (x(r.first_frame.0), x(r.last_frame.0 + 1));
        let colour = PALETTE[r.track_id.rem_euclid(PALETTE.len() as i32) as usize];
        let _ = writeln!(
            svg,
            r#"<rect x="{a:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{colour}"/>"#,
            30.0 + row_h * i as f64,
            (b - a).max(0.5),
            row_h * 0.8
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// Bars after labeling: one row per marker with the pieces assigned to it, and a last row
/// with the outliers and rejected pieces (red).
pub fn bars_after(rows: &[LabelAssignment], markers: usize, frames: u64) -> String {
    let (w, row_h) = (1000.0, 18.0);
    let h = 40.0 + row_h * (markers + 1) as f64 + 20.0;
    let mut svg = String::new();
    let assigned = rows.iter().filter(|r| r.marker.is_some()).count();
    header(
        &mut svg,
        w,
        h,
        &format!("after labeling: {assigned} of {} pieces on {markers} markers; last row: outliers", rows.len()),
    );
    let x = |f: u64| 60.0 + (w - 70.0) * f as f64 / frames.max(1) as f64;
    for m in 0..=markers {
        let y = 30.0 + row_h * m as f64;
        let label = if m < markers { format!("m{m}") } else { "out".into() };
        let _ = writeln!(svg, r#"<text x="10" y="{:.1}">{label}</text>"#, y + row_h * 0.7);
    }
    for (k, r) in rows.iter().enumerate() {
        let (row, colour) = match (r.marker, r.status) {
            (Some(m), _) => (m as usize, PALETTE[k % PALETTE.len()]),
            (None, LabelStatus::Unresolved) => (markers, "#999999"),
            (None, _) => (markers, "#d62728"),
        };
        let (a, b) = (x(r.first_frame.0), x(r.last_frame.0 + 1));
        let _ = writeln!(
            svg,
            r#"<rect x="{a:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{colour}"/>"#,
            32.0 + row_h * row as f64,
            (b - a).max(0.5),
            row_h - 4.0
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// Every marker's local x, y and z over the labeled frames (filled values in grey).
pub fn traces(frames: &[LabeledFrame], markers: usize) -> String {
    let (cell_w, cell_h) = (320.0, 46.0);
    let (w, h) = (60.0 + 3.0 * cell_w, 50.0 + cell_h * markers as f64);
    let mut svg = String::new();
    header(
        &mut svg,
        w,
        h,
        "each marker's position in the sensor's local frame (mm) over the take: x, y, z; grey: filled",
    );
    for (c, axis) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(svg, r#"<text x="{:.1}" y="34">{axis}</text>"#, 60.0 + cell_w * c as f64 + cell_w / 2.0);
    }
    let n = frames.len().max(2);
    for m in 0..markers {
        let y0 = 40.0 + cell_h * m as f64;
        let _ = writeln!(svg, r#"<text x="10" y="{:.1}">m{m}</text>"#, y0 + cell_h / 2.0);
        for c in 0..3 {
            let x0 = 60.0 + cell_w * c as f64;
            let values: Vec<Option<(f64, bool)>> = frames
                .iter()
                .map(|f| {
                    let v = f64::from(f.local_mm.get(m)?[c]);
                    v.is_finite().then(|| (v, f.filled.get(m).copied().unwrap_or(false)))
                })
                .collect();
            let (lo, hi) = values
                .iter()
                .flatten()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &(v, _)| (l.min(v), h.max(v)));
            let _ = writeln!(
                svg,
                r##"<rect x="{x0}" y="{y0}" width="{}" height="{}" fill="none" stroke="#ccc"/>"##,
                cell_w - 8.0,
                cell_h - 6.0
            );
            if !lo.is_finite() {
                continue;
            }
            let span = (hi - lo).max(1.0);
            for filled in [false, true] {
                let mut path = String::new();
                let mut pen_up = true;
                for (i, v) in values.iter().enumerate() {
                    match v {
                        Some((v, f)) if *f == filled => {
                            let px = x0 + (cell_w - 8.0) * i as f64 / (n - 1) as f64;
                            let py = y0 + (cell_h - 8.0) * (1.0 - (v - lo) / span) + 1.0;
                            let _ = write!(path, "{}{px:.1},{py:.1} ", if pen_up { "M" } else { "L" });
                            pen_up = false;
                        }
                        _ => pen_up = true,
                    }
                }
                if !path.is_empty() {
                    let colour = if filled { "#aaaaaa" } else { PALETTE[m % PALETTE.len()] };
                    let _ = writeln!(svg, r#"<path d="{path}" fill="none" stroke="{colour}" stroke-width="0.8"/>"#);
                }
            }
            let _ = writeln!(
                svg,
                r##"<text x="{:.1}" y="{:.1}" font-size="9" fill="#666">{lo:.0}..{hi:.0}</text>"##,
                x0 + 2.0,
                y0 + 9.0
            );
        }
    }
    svg.push_str("</svg>\n");
    svg
}
