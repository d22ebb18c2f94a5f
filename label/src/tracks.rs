//! Marker tracks cut into pieces that each follow one physical marker at most.
//!
//! A mocap track is cut where it is missing for a frame (a reappearance is a new piece),
//! where it jumps farther in one frame than a marker can move (a swap: the id continued on
//! another marker), and where a correction says so.

use std::collections::BTreeMap;

/// One mocap frame's markers: `(track id, position mm)`; a frame's index is its place in
/// the slice of frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    /// The markers seen.
    pub markers: Vec<(i32, [f64; 3])>,
}

/// A stretch of one track between cuts.
#[derive(Clone, Debug, PartialEq)]
pub struct Piece {
    /// The mocap track id it comes from.
    pub source_track: i32,
    /// Its frames and positions, in order.
    pub observations: Vec<(usize, [f64; 3])>,
    /// Why it starts where it does.
    pub cut: Cut,
}

/// Why a piece starts where it does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cut {
    /// The track starts here.
    Start,
    /// The track was missing in the frame before.
    Gap,
    /// The track jumped farther than the jump threshold.
    Jump,
    /// A correction split the track here.
    Correction,
}

impl Piece {
    /// The first frame.
    pub fn first(&self) -> usize {
        self.observations.first().map_or(0, |o| o.0)
    }

    /// The last frame.
    pub fn last(&self) -> usize {
        self.observations.last().map_or(0, |o| o.0)
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Per frame, the `(piece, position)` of every marker seen.
pub type FramePieces = Vec<Vec<(usize, [f64; 3])>>;

/// Cuts every track of `frames` into pieces (ordered by first frame, then track id), cutting
/// at gaps, at jumps over `jump_mm` between consecutive frames, and at `splits` (track,
/// first frame of the new piece). Returns the pieces and, per frame, `(piece, position)`.
pub fn pieces(frames: &[Frame], jump_mm: f64, splits: &[(i32, usize)]) -> (Vec<Piece>, FramePieces) {
    let mut open: BTreeMap<i32, Piece> = BTreeMap::new();
    let mut done: Vec<Piece> = Vec::new();
    for (t, frame) in frames.iter().enumerate() {
        for &(track, p) in &frame.markers {
            let cut = match open.get(&track) {
                None => Some(Cut::Start),
                Some(piece) => {
                    let &(last_t, last_p) = piece.observations.last().unwrap_or(&(t, p));
                    if splits.contains(&(track, t)) {
                        Some(Cut::Correction)
                    } else if last_t + 1 != t {
                        Some(Cut::Gap)
                    } else if dist(last_p, p) > jump_mm {
                        Some(Cut::Jump)
                    } else {
                        None
                    }
                }
            };
            match cut {
                None => {
                    if let Some(piece) = open.get_mut(&track) {
                        piece.observations.push((t, p));
                    }
                }
                Some(cut) => {
                    let fresh = Piece { source_track: track, observations: vec![(t, p)], cut };
                    if let Some(old) = open.insert(track, fresh) {
                        done.push(old);
                    }
                }
            }
        }
    }
    done.extend(open.into_values());
    done.sort_by_key(|p| (p.first(), p.source_track, p.observations.len()));
    let mut per_frame = vec![Vec::new(); frames.len()];
    for (i, piece) in done.iter().enumerate() {
        for &(t, p) in &piece.observations {
            per_frame[t].push((i, p));
        }
    }
    (done, per_frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuts_at_gaps_jumps_and_corrections() {
        let f = |ms: &[(i32, f64)]| Frame { markers: ms.iter().map(|&(t, x)| (t, [x, 0.0, 0.0])).collect() };
        let frames = vec![
            f(&[(1, 0.0), (2, 100.0)]),
            f(&[(1, 1.0), (2, 101.0)]),
            f(&[(2, 140.0)]),           // 2 jumps 39 mm: a swap
            f(&[(1, 3.0), (2, 141.0)]), // 1 comes back after a gap
            f(&[(1, 4.0), (2, 142.0)]), // a correction splits 1 here
        ];
        let (pieces, per_frame) = pieces(&frames, 20.0, &[(1, 4)]);
        let summary: Vec<(i32, usize, usize, Cut)> =
            pieces.iter().map(|p| (p.source_track, p.first(), p.last(), p.cut)).collect();
        assert_eq!(
            summary,
            vec![
                (1, 0, 1, Cut::Start),
                (2, 0, 1, Cut::Start),
                (2, 2, 4, Cut::Jump),
                (1, 3, 3, Cut::Gap),
                (1, 4, 4, Cut::Correction)
            ]
        );
        assert_eq!(per_frame[4].iter().map(|o| o.0).collect::<Vec<_>>(), vec![2, 4]);
    }
}
