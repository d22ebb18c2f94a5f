//! The demo report's other figures: each marker's mean error drawn where it sits on the
//! flat layout, and every cell's capacitance over the test take.

use std::path::Path;

use crate::Context;
use stretchcap_charts::{LayoutValues, layout_values, many_lines};
use stretchcap_learn::ErrorStats;
use stretchcap_schemas::streams::CellFrame;
use stretchcap_sessions::{Manifest, StreamReader};
use stretchcap_stages::training_data::session_layout;

/// The layout of `session` with `stats`' per-marker mean error at each marker cell.
pub fn marker_error_map(session: &Path, model: &str, stats: &ErrorStats) -> crate::Result<String> {
    let manifest = Manifest::read(session).with_context(|| format!("reading {}", session.display()))?;
    let layout = session_layout(session, &manifest)?;
    let ring = |p: &geo::Polygon<f64>| p.exterior().points().map(|q| (q.x(), q.y())).collect::<Vec<_>>();
    let picture = LayoutValues {
        outline: layout.outline.iter().map(|p| (p[0], p[1])).collect(),
        cells: layout.cells.iter().map(|c| ring(&c.polygon)).collect(),
        markers: layout
            .markers
            .iter()
            .enumerate()
            .map(|(k, &cell)| {
                let c = layout.cells[cell].centroid;
                ((c[0], c[1]), format!("m{k}"), stats.per_marker_mean_mm.get(k).copied().flatten())
            })
            .collect(),
        value_name: format!("{model} mean marker error on the test take (mm)"),
    };
    Ok(layout_values(
        &format!("{model}: each marker's mean error, where it sits on the sheet ({})", layout.name),
        &picture,
    )?)
}

/// Every cell's capacitance over `session`, as a ratio to its first complete round.
pub fn cell_traces(session: &Path) -> crate::Result<String> {
    let frames = StreamReader::<CellFrame>::open(session)?.read_all()?;
    let first = frames.iter().find(|f| f.complete).context(format!("{}: no complete round", session.display()))?;
    let t0 = first.host_time_ns.0;
    let cells = first.cells_pf.len();
    let lines: Vec<Vec<(f64, f64)>> = (0..cells)
        .map(|c| {
            frames
                .iter()
                .map(|f| {
                    let t = f.host_time_ns.0.saturating_sub(t0) as f64 * 1e-9;
                    let v = match (f.complete, f.cells_pf.get(c)) {
                        (true, Some(v)) if first.cells_pf[c] > 0.0 => v / first.cells_pf[c],
                        _ => f64::NAN,
                    };
                    (t, v)
                })
                .collect()
        })
        .collect();
    Ok(many_lines(
        &format!("every cell's capacitance over the test take ({cells} cells; incomplete rounds are gaps)"),
        "time (s)",
        "C / C at the first round",
        &lines,
    )?)
}
