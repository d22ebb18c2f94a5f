//! Training frames: the local frame `T(t)` from the three frame markers and every marker's
//! position in it.

use stretchcap_deform::{Rigid, procrustes};

use crate::labeler::{LabelError, Labeler};

/// One frame's labeled markers in the sensor's local frame.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalFrame {
    /// Rest frame → room: the rigid fit of the rest frame-marker triangle onto the frame
    /// markers (seen, or filled), if all three are there.
    pub transform: Option<Rigid>,
    /// Each marker's position in the rest (local) frame, if seen or filled.
    pub local_mm: Vec<Option<[f64; 3]>>,
    /// Which markers were filled from the proxy.
    pub filled: Vec<bool>,
    /// Every marker present (seen or filled) and the frame transform known.
    pub kept: bool,
}

/// Builds the local frame of one frame whose labeled markers are `seen` (room positions,
/// `None` where not seen), filling the missing ones (frame markers included) from a proxy
/// fitted to the seen ones if `fill` (and at least three are seen).
pub fn local_frame(labeler: &mut Labeler, seen: &[Option<[f64; 3]>], fill: bool) -> Result<LocalFrame, LabelError> {
    let n = seen.len();
    let rest = labeler.rest_markers();
    let fm = labeler.model().frame_markers;
    let mut room: Vec<Option<[f64; 3]>> = seen.to_vec();
    let mut filled = vec![false; n];
    let present = room.iter().filter(|p| p.is_some()).count();
    if fill && present >= 3 && present < n {
        // Missing markers (frame markers included) from a proxy fitted to the seen ones.
        let labeled: Vec<(usize, [f64; 3])> = room.iter().enumerate().filter_map(|(m, p)| p.map(|p| (m, p))).collect();
        let predicted = labeler.predict(&labeled)?;
        for m in 0..n {
            if room[m].is_none() {
                room[m] = predicted.get(m).copied();
                filled[m] = room[m].is_some();
            }
        }
    }
    let transform = match fm.map(|m| room.get(m).copied().flatten()) {
        [Some(a), Some(b), Some(c)] => Some(procrustes(&fm.map(|m| rest[m]), &[a, b, c])),
        _ => None,
    };
    let local_mm: Vec<Option<[f64; 3]>> = match transform {
        Some(t) => {
            let inv = t.inverse();
            room.iter().map(|p| p.map(|p| inv.apply(p))).collect()
        }
        None => vec![None; n],
    };
    let kept = transform.is_some() && local_mm.iter().all(Option::is_some);
    Ok(LocalFrame { transform, local_mm, filled, kept })
}
