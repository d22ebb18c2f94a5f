//! A whole take through the labeler: `mocap_frames` (and `synced_frames`, if the session
//! has them) in; `label_assignments` and `labeled_frames` rows and a summary out. The
//! conversion between the session's rows and `stretchcap-label`'s types lives here.

use std::collections::BTreeMap;

use serde::Serialize;
use stretchcap_deform::TriMesh;
use stretchcap_label::frames::local_frame;
use stretchcap_label::tracks::Cut;
use stretchcap_label::{
    Corrections, Frame, LabelError, LabelParams, Labeler, Labeling, MarkerModel, PieceLabel, Verdict,
};
use stretchcap_schemas::streams::{LabelAssignment, LabelStatus, LabeledFrame, MocapFrame, SyncedFrame};
use stretchcap_schemas::{FrameIndex, HostTimeNs};
use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sensor::{Layout, SensorMesh};

/// Why a layout gives no marker model.
#[derive(Debug, thiserror::Error)]
pub enum MarkerModelError {
    /// The layout could not be meshed.
    #[error("meshing the layout: {0}")]
    Mesh(#[from] stretchcap_sensor::MeshError),
    /// A frame marker names a marker the layout does not have.
    #[error("frame marker {marker} does not exist; the layout has {markers} markers")]
    NoFrameMarker {
        /// The index asked for.
        marker: usize,
        /// Markers in the layout.
        markers: usize,
    },
    /// The mesh is not a valid triangle mesh for the deformation.
    #[error("the layout's mesh: {0}")]
    Deform(#[from] stretchcap_deform::DeformError),
}

/// The labeler's model of a layout: its rest mesh, marker vertices and frame markers
/// (`frame_markers` overrides the layout's, as indices into its markers).
pub fn marker_model(layout: &Layout, frame_markers: Option<[usize; 3]>) -> Result<MarkerModel, MarkerModelError> {
    let mesh = build_mesh(layout, MeshParams::default())?;
    marker_model_of_mesh(layout, &mesh, frame_markers)
}

/// [`marker_model`] from the layout's mesh, already built.
pub fn marker_model_of_mesh(
    layout: &Layout,
    mesh: &SensorMesh,
    frame_markers: Option<[usize; 3]>,
) -> Result<MarkerModel, MarkerModelError> {
    let marker_vertices: Vec<u32> = layout.markers.iter().map(|&c| mesh.cell_center[c]).collect();
    let frame_markers = frame_markers.unwrap_or_else(|| layout.frame_marker_indices());
    if let Some(&f) = frame_markers.iter().find(|&&f| f >= marker_vertices.len()) {
        return Err(MarkerModelError::NoFrameMarker { marker: f, markers: marker_vertices.len() });
    }
    let mesh = TriMesh::new(mesh.rest.clone(), mesh.triangles.clone())?;
    Ok(MarkerModel { mesh, marker_vertices, frame_markers })
}

/// What `stretchcap label --json` prints.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LabelSummary {
    /// Distinct mocap track ids.
    pub tracks_in: usize,
    /// Pieces after cutting at gaps, jumps and splits.
    pub pieces: usize,
    /// Pieces assigned to a marker (frame markers and pins included).
    pub tracks_assigned: usize,
    /// Pieces dropped as outliers.
    pub outliers: usize,
    /// Pieces dropped as ambiguous (two marker vertices about as near).
    pub ambiguous: usize,
    /// Pieces rejected by corrections.
    pub rejected: usize,
    /// Pieces never judged (no frame with enough labeled markers).
    pub unresolved: usize,
    /// Labeled frames written (rounds, or mocap frames for a mocap-only session).
    pub frames: usize,
    /// Of those, frames with every marker and the local frame.
    pub frames_kept: usize,
    /// Of the kept frames, those with at least one marker filled from the proxy.
    pub frames_filled: usize,
    /// Mocap observations in assigned pieces, of all observations.
    pub observations_assigned: usize,
    /// All mocap observations.
    pub observations: usize,
    /// The anchor (mocap) frame.
    pub anchor_frame: usize,
    /// Proxy deformations solved.
    pub proxies: usize,
    /// Whether labeled frames come from synchronized rounds (else from mocap frames).
    pub from_rounds: bool,
}

/// The labeled take.
#[derive(Clone, Debug, Default)]
pub struct LabeledTake {
    /// One row per piece.
    pub assignments: Vec<LabelAssignment>,
    /// One row per round (or mocap frame).
    pub frames: Vec<LabeledFrame>,
    /// The summary.
    pub summary: LabelSummary,
}

fn status(v: Verdict) -> LabelStatus {
    match v {
        Verdict::FrameMarker => LabelStatus::FrameMarker,
        Verdict::Assigned => LabelStatus::Assigned,
        Verdict::Pinned => LabelStatus::Pinned,
        Verdict::Outlier => LabelStatus::Outlier,
        Verdict::Rejected => LabelStatus::Rejected,
        Verdict::Unresolved => LabelStatus::Unresolved,
        Verdict::Ambiguous => LabelStatus::Ambiguous,
    }
}

fn cut_name(c: Cut) -> &'static str {
    match c {
        Cut::Start => "start",
        Cut::Gap => "gap",
        Cut::Jump => "jump",
        Cut::Correction => "correction",
    }
}

pub(crate) fn labeled_row(
    labeler: &mut Labeler,
    frame: FrameIndex,
    host_time_ns: HostTimeNs,
    seen: &[Option<[f64; 3]>],
    fill: bool,
) -> Result<LabeledFrame, LabelError> {
    let l = local_frame(labeler, seen, fill)?;
    let local_to_room =
        l.transform.map_or_else(Vec::new, |t| (0..3).flat_map(|i| [t.r[i][0], t.r[i][1], t.r[i][2], t.t[i]]).collect());
    Ok(LabeledFrame {
        frame,
        host_time_ns,
        kept: l.kept,
        filled_markers: l.filled.iter().filter(|&&f| f).count() as u32,
        local_to_room,
        local_mm: l.local_mm.iter().map(|p| p.map_or([f32::NAN; 3], |p| p.map(|c| c as f32))).collect(),
        filled: l.filled,
    })
}

/// Labels a take. `mocap` are the session's mocap frames in order; `synced`, its rounds
/// (empty for a mocap-only session, whose labeled frames are then its mocap frames).
pub fn label_take(
    labeler: &mut Labeler,
    mocap: &[MocapFrame],
    synced: &[SyncedFrame],
    corrections: &Corrections,
    fill: bool,
) -> Result<LabeledTake, LabelError> {
    let frames: Vec<Frame> = mocap
        .iter()
        .map(|f| Frame {
            markers: f.markers.iter().map(|m| (m.track_id, [m.x_mm, m.y_mm, m.z_mm].map(f64::from))).collect(),
        })
        .collect();
    let labeling = labeler.label(&frames, corrections)?;
    let n_markers = labeler.model().marker_vertices.len();
    let assignments = assignment_rows(&labeling, labeler, mocap);
    let mut rows = Vec::new();
    if synced.is_empty() {
        for (t, f) in mocap.iter().enumerate() {
            let mut seen = vec![None; n_markers];
            for &(p, m) in &labeling.frame_labels[t] {
                let track = labeling.pieces[p].piece.source_track;
                seen[m] = frames[t].markers.iter().find(|x| x.0 == track).map(|x| x.1);
            }
            rows.push(labeled_row(labeler, f.frame, f.host_time_ns, &seen, fill)?);
        }
    } else {
        // Each track's pieces with their arrival-time spans; a round's marker belongs to the
        // piece of its track nearest in time (exposures precede arrivals by a few ms).
        let mut spans: BTreeMap<i32, Vec<(u64, u64, usize)>> = BTreeMap::new();
        for (p, l) in labeling.pieces.iter().enumerate() {
            let host = |t: usize| mocap.get(t).map_or(0, |f| f.host_time_ns.0);
            spans.entry(l.piece.source_track).or_default().push((host(l.piece.first()), host(l.piece.last()), p));
        }
        for s in synced {
            let t = s.host_time_ns.0;
            let mut seen = vec![None; n_markers];
            for m in &s.markers {
                let Some(list) = spans.get(&m.track_id) else { continue };
                let gap = |&(a, b, _): &(u64, u64, usize)| {
                    if t < a { a - t } else { t.saturating_sub(b) }
                };
                let Some(&(_, _, p)) = list.iter().min_by_key(|s| gap(s)) else { continue };
                if let Some(marker) = labeling.pieces[p].marker.filter(|_| labeling.pieces[p].verdict.is_labeled()) {
                    seen[marker] = Some([m.x_mm, m.y_mm, m.z_mm].map(f64::from));
                }
            }
            rows.push(labeled_row(labeler, FrameIndex(s.round_seq), s.host_time_ns, &seen, fill)?);
        }
    }
    let count = |v: Verdict| labeling.pieces.iter().filter(|p| p.verdict == v).count();
    let observations: usize = labeling.pieces.iter().map(|p| p.piece.observations.len()).sum();
    let observations_assigned: usize =
        labeling.pieces.iter().filter(|p| p.verdict.is_labeled()).map(|p| p.piece.observations.len()).sum();
    let summary = LabelSummary {
        tracks_in: labeling
            .pieces
            .iter()
            .map(|p| p.piece.source_track)
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        pieces: labeling.pieces.len(),
        tracks_assigned: count(Verdict::Assigned) + count(Verdict::FrameMarker) + count(Verdict::Pinned),
        outliers: count(Verdict::Outlier),
        ambiguous: count(Verdict::Ambiguous),
        rejected: count(Verdict::Rejected),
        unresolved: count(Verdict::Unresolved),
        frames: rows.len(),
        frames_kept: rows.iter().filter(|r| r.kept).count(),
        frames_filled: rows.iter().filter(|r| r.kept && r.filled_markers > 0).count(),
        observations_assigned,
        observations,
        anchor_frame: labeling.anchor_frame,
        proxies: labeling.proxies,
        from_rounds: !synced.is_empty(),
    };
    Ok(LabeledTake { assignments, frames: rows, summary })
}

fn assignment_rows(labeling: &Labeling, labeler: &Labeler, mocap: &[MocapFrame]) -> Vec<LabelAssignment> {
    let at = |t: usize| mocap.get(t).map_or((FrameIndex(t as u64), HostTimeNs(0)), |f| (f.frame, f.host_time_ns));
    labeling
        .pieces
        .iter()
        .enumerate()
        .map(|(i, l)| assignment_row(i, l, &labeler.model().marker_vertices, at))
        .collect()
}

/// The `label_assignments` row of piece `i`; `at` gives a frame index's frame number and
/// host time.
pub(crate) fn assignment_row(
    i: usize,
    l: &PieceLabel,
    marker_vertices: &[u32],
    at: impl Fn(usize) -> (FrameIndex, HostTimeNs),
) -> LabelAssignment {
    let marker = l.marker.filter(|_| l.verdict.is_labeled());
    LabelAssignment {
        piece: i as u32,
        track_id: l.piece.source_track,
        cut: cut_name(l.piece.cut).into(),
        marker: marker.map(|m| m as u32),
        vertex: marker.and_then(|m| marker_vertices.get(m).copied()),
        status: status(l.verdict),
        mean_distance_mm: l.mean_distance_mm,
        frames_used: l.frames_used as u32,
        frames: l.piece.observations.len() as u32,
        first_frame: at(l.piece.first()).0,
        last_frame: at(l.piece.last()).0,
        host_time_ns: at(l.piece.first()).1,
    }
}

/// The labeler's settings from the session config's `[label]` section.
pub fn label_params(c: &stretchcap_settings::LabelConfig) -> LabelParams {
    LabelParams {
        threshold_mm: c.threshold_mm,
        jump_mm: c.jump_mm,
        frames_per_track: c.frames_per_track,
        ..LabelParams::default()
    }
}
