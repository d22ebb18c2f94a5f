//! The pictures of `stretchcap label --report DIR`, for the paper's manual inspection: the
//! marker-label bars before and after labeling (its Fig. 11) and every marker's local x, y, z
//! over the take. The data is laid out here; `stretchcap-charts` draws it.

use stretchcap_charts::{ChartError, Rgb, Span, Trace, palette, small_multiples, span_rows};
use stretchcap_schemas::streams::{LabelAssignment, LabelStatus, LabeledFrame};

const GREY: Rgb = Rgb(0x99, 0x99, 0x99);
const RED: Rgb = Rgb(0xd6, 0x27, 0x28);

fn span(row: usize, r: &LabelAssignment, colour: Rgb) -> Span {
    Span { row, first: r.first_frame.0 as f64, last: (r.last_frame.0 + 1) as f64, colour }
}

/// Bars before labeling: one row per piece of track, over the frames where it is visible.
pub fn bars_before(rows: &[LabelAssignment], frames: u64) -> Result<String, ChartError> {
    let row_h = 2.0_f64.max(600.0 / rows.len().max(1) as f64).min(8.0);
    let spans: Vec<Span> =
        rows.iter().enumerate().map(|(i, r)| span(i, r, palette(r.track_id.rem_euclid(8) as usize))).collect();
    let title = format!("{} track pieces as the mocap system reported them (x: frame 0–{frames})", rows.len());
    span_rows(&title, rows.len(), row_h, &[], frames as f64, &spans)
}

/// Bars after labeling: one row per marker with the pieces assigned to it, and a last row
/// with the outliers (red) and unresolved pieces (grey).
pub fn bars_after(rows: &[LabelAssignment], markers: usize, frames: u64) -> Result<String, ChartError> {
    let assigned = rows.iter().filter(|r| r.marker.is_some()).count();
    let spans: Vec<Span> = rows
        .iter()
        .enumerate()
        .map(|(k, r)| match (r.marker, r.status) {
            (Some(m), _) => span(m as usize, r, palette(k)),
            (None, LabelStatus::Unresolved) => span(markers, r, GREY),
            (None, _) => span(markers, r, RED),
        })
        .collect();
    let labels: Vec<String> = (0..markers).map(|m| format!("m{m}")).chain(["out".to_string()]).collect();
    let title = format!("after labeling: {assigned} of {} pieces on {markers} markers; last row: outliers", rows.len());
    span_rows(&title, markers + 1, 18.0, &labels, frames as f64, &spans)
}

/// Every marker's local x, y and z over the labeled frames (filled values in grey).
pub fn traces(frames: &[LabeledFrame], markers: usize) -> Result<String, ChartError> {
    let cells: Vec<Vec<Trace>> = (0..markers)
        .map(|m| {
            (0..3)
                .map(|c| Trace {
                    values: frames
                        .iter()
                        .map(|f| {
                            let v = f64::from(f.local_mm.get(m)?[c]);
                            v.is_finite().then(|| (v, f.filled.get(m).copied().unwrap_or(false)))
                        })
                        .collect(),
                    colour: palette(m),
                    alt: Rgb(0xaa, 0xaa, 0xaa),
                })
                .collect()
        })
        .collect();
    let rows: Vec<String> = (0..markers).map(|m| format!("m{m}")).collect();
    let cols: Vec<String> = ["x", "y", "z"].map(String::from).to_vec();
    small_multiples(
        "each marker's position in the sensor's local frame (mm) over the take: x, y, z; grey: filled",
        &rows,
        &cols,
        &cells,
    )
}
