//! The labeler online: tracks labeled as they appear, for the live graph.
//!
//! The first `anchor_frames` frames are buffered and labeled as a batch (the anchor and the
//! pieces in them). After that, every new piece is judged once it has been seen for
//! `decide_after` frames (or has ended), from the frames seen so far, by the same rules as
//! the batch labeler's; an ambiguous or not yet confident piece waits for more frames, up to
//! `max_wait`, and is then judged for good. Frames older than `window` are forgotten, so
//! memory stays bounded over a long session: the frames are renumbered from the oldest one
//! kept once a window's worth has been forgotten, a judged piece that is still open keeps
//! only its first and latest observation, and an ended, judged piece out of the window keeps
//! none (its decision was returned when it was made). Frame numbers in and out of the
//! labeler stay those of the whole session.

use std::collections::BTreeMap;

use crate::labeler::{LabelError, Labeler, PieceLabel, Verdict};
use crate::tracks::{Cut, Frame, Piece};

/// How the online labeler waits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnlineParams {
    /// Frames a new piece is watched before it is first judged.
    pub decide_after: usize,
    /// Frames after which an undecided piece is judged for good.
    pub max_wait: usize,
    /// Frames kept for judging (older ones are forgotten).
    pub window: usize,
}

impl Default for OnlineParams {
    fn default() -> Self {
        OnlineParams { decide_after: 24, max_wait: 480, window: 2400 }
    }
}

/// A decision about a piece.
#[derive(Clone, Debug, PartialEq)]
pub struct OnlineDecision {
    /// The piece's index.
    pub piece: usize,
    /// Its label (piece, verdict, marker, distance).
    pub label: PieceLabel,
    /// The frame at which it was decided.
    pub at_frame: usize,
}

/// Labels frames one at a time.
pub struct OnlineLabeler {
    labeler: Labeler,
    params: OnlineParams,
    per_frame: Vec<Vec<(usize, [f64; 3])>>,
    frame_labels: Vec<Vec<(usize, usize)>>,
    version: Vec<u64>,
    pieces: Vec<PieceLabel>,
    settled: Vec<bool>,
    open: BTreeMap<i32, usize>,
    anchored: bool,
    /// The next frame at which anchoring is tried.
    next_anchor_try: usize,
    forgotten: usize,
    /// Pieces not yet judged.
    unsettled: Vec<usize>,
    /// Ended pieces whose observations are still held, oldest end first.
    ended_pieces: std::collections::VecDeque<usize>,
    /// The session frame number of local frame 0 (frames are renumbered as they are
    /// forgotten).
    base: usize,
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl OnlineLabeler {
    /// An online labeler around `labeler`.
    pub fn new(labeler: Labeler, params: OnlineParams) -> OnlineLabeler {
        OnlineLabeler {
            labeler,
            params,
            per_frame: Vec::new(),
            frame_labels: Vec::new(),
            version: Vec::new(),
            pieces: Vec::new(),
            settled: Vec::new(),
            open: BTreeMap::new(),
            anchored: false,
            next_anchor_try: 0,
            forgotten: 0,
            unsettled: Vec::new(),
            ended_pieces: std::collections::VecDeque::new(),
            base: 0,
        }
    }

    /// Every piece so far; observations use local frame numbers (the session frame minus
    /// [`OnlineLabeler::first_held_frame`]), and judged pieces out of the window hold none.
    pub fn pieces(&self) -> &[PieceLabel] {
        &self.pieces
    }

    /// What is held now: frames and piece observations (for memory checks and meters).
    pub fn held(&self) -> (usize, usize) {
        (self.per_frame.len(), self.pieces.iter().map(|p| p.piece.observations.len()).sum())
    }

    /// The session frame number of the oldest frame still held.
    pub fn first_held_frame(&self) -> usize {
        self.base
    }

    /// Piece `p`'s label with session frame numbers.
    fn decision(&self, p: usize, at: usize) -> OnlineDecision {
        let mut label = self.pieces[p].clone();
        for o in &mut label.piece.observations {
            o.0 += self.base;
        }
        OnlineDecision { piece: p, label, at_frame: at + self.base }
    }

    /// The labeler (for local frames).
    pub fn labeler_mut(&mut self) -> &mut Labeler {
        &mut self.labeler
    }

    /// The marker that track `track`'s latest piece was assigned to, if any.
    pub fn marker_of_track(&self, track: i32) -> Option<usize> {
        let p = self.open.get(&track).copied().or_else(|| {
            self.ended_pieces.iter().rev().copied().find(|&p| self.pieces[p].piece.source_track == track)
        })?;
        if self.settled[p] && self.pieces[p].verdict.is_labeled() { self.pieces[p].marker } else { None }
    }

    /// The labeled markers of session frame `t` as `(track id, marker)`, while `t` is in the
    /// window.
    pub fn frame_markers(&self, t: usize) -> Vec<(i32, usize)> {
        let Some(t) = t.checked_sub(self.base) else { return Vec::new() };
        self.frame_labels
            .get(t)
            .map(|l| l.iter().map(|&(p, m)| (self.pieces[p].piece.source_track, m)).collect())
            .unwrap_or_default()
    }

    fn label_piece(&mut self, p: usize) {
        if let (true, Some(m)) = (self.pieces[p].verdict.is_labeled(), self.pieces[p].marker) {
            for &(t, _) in &self.pieces[p].piece.observations {
                if t >= self.forgotten {
                    self.frame_labels[t].push((p, m));
                    self.version[t] += 1;
                }
            }
        }
    }

    /// Takes the next frame; returns the pieces decided with it.
    pub fn push(&mut self, frame: &Frame) -> Result<Vec<OnlineDecision>, LabelError> {
        let t = self.per_frame.len();
        let jump = self.labeler.params().jump_mm;
        self.per_frame.push(Vec::new());
        self.frame_labels.push(Vec::new());
        self.version.push(0);
        let mut still_open = BTreeMap::new();
        for &(track, pos) in &frame.markers {
            let continues = self.open.get(&track).copied().filter(|&p| {
                let last = self.pieces[p].piece.observations.last().copied();
                last.is_some_and(|(lt, lp)| lt + 1 == t && dist(lp, pos) <= jump)
            });
            let p = match continues {
                Some(p) => p,
                None => {
                    let cut = if self.open.contains_key(&track) { Cut::Jump } else { Cut::Start };
                    self.pieces.push(PieceLabel {
                        piece: Piece { source_track: track, observations: Vec::new(), cut },
                        marker: None,
                        verdict: Verdict::Unresolved,
                        mean_distance_mm: f64::INFINITY,
                        frames_used: 0,
                    });
                    self.settled.push(false);
                    self.unsettled.push(self.pieces.len() - 1);
                    self.pieces.len() - 1
                }
            };
            // A judged piece is never judged again: its first and latest observation do.
            let judged = self.anchored && self.settled[p];
            let obs = &mut self.pieces[p].piece.observations;
            if judged && obs.len() >= 2 {
                let n = obs.len();
                obs[n - 1] = (t, pos);
            } else {
                obs.push((t, pos));
            }
            self.per_frame[t].push((p, pos));
            if let (true, Some(m)) = (self.settled[p], self.pieces[p].marker)
                && self.pieces[p].verdict.is_labeled()
            {
                self.frame_labels[t].push((p, m));
                self.version[t] += 1;
            }
            still_open.insert(track, p);
        }
        let ended: Vec<usize> = self.open.values().copied().filter(|p| !still_open.values().any(|q| q == p)).collect();
        self.open = still_open;
        self.ended_pieces.extend(ended.iter().copied());
        let mut decided = Vec::new();
        if !self.anchored {
            let window = self.labeler.params().anchor_frames.max(1);
            if t + 1 >= window && t >= self.next_anchor_try {
                // The last `window` frames; tried again half a window later if none will do.
                let start = t + 1 - window;
                let judged_before = self.settled.clone();
                let found = self.labeler.anchor(
                    start,
                    &self.per_frame,
                    &mut self.pieces,
                    &mut self.settled,
                    &mut self.frame_labels,
                    &mut self.version,
                );
                match found {
                    Ok(_) => {}
                    Err(LabelError::NoAnchor(_)) => {
                        self.next_anchor_try = t + window / 2;
                        self.forget(t, &mut decided);
                        return Ok(decided);
                    }
                    Err(e) => return Err(e),
                }
                self.anchored = true;
                self.unsettled.retain(|&p| !self.settled[p]);
                let newly: Vec<usize> = judged_before
                    .iter()
                    .enumerate()
                    .filter(|&(p, &was)| !was && self.settled[p])
                    .map(|(p, _)| p)
                    .collect();
                for p in newly {
                    decided.push(self.decision(p, t));
                }
            }
            self.forget(t, &mut decided);
            return Ok(decided);
        }
        let waiting = std::mem::take(&mut self.unsettled);
        for p in waiting {
            let seen = self.pieces[p].piece.observations.len();
            let has_ended = ended.contains(&p);
            let age = t.saturating_sub(self.pieces[p].piece.first());
            if seen < self.params.decide_after && !has_ended {
                self.unsettled.push(p);
                continue;
            }
            let final_call = has_ended || age >= self.params.max_wait;
            let done = self.labeler.assign(
                p,
                &self.per_frame,
                &mut self.pieces,
                &self.frame_labels,
                &self.version,
                final_call,
            )?;
            if done || final_call {
                if !done {
                    self.pieces[p].verdict = Verdict::Unresolved;
                }
                self.settled[p] = true;
                self.label_piece(p);
                decided.push(self.decision(p, t));
            } else {
                self.unsettled.push(p);
            }
        }
        self.forget(t, &mut decided);
        Ok(decided)
    }

    /// Forgets the frames that fell out of the window at local frame `t`, retires the ended,
    /// judged pieces out of it, and renumbers once a window's worth has been forgotten.
    /// Before the anchor is found, an ended piece out of the window can never be labeled: it
    /// is judged unresolved then (added to `decided`), so that a take without an anchor
    /// holds a window, not everything.
    fn forget(&mut self, t: usize, decided: &mut Vec<OnlineDecision>) {
        let horizon = (t + 1).saturating_sub(self.params.window);
        while self.forgotten < horizon {
            self.per_frame[self.forgotten] = Vec::new();
            self.frame_labels[self.forgotten] = Vec::new();
            self.forgotten += 1;
        }
        self.labeler.forget_before(horizon);
        if !self.anchored {
            let mut gave_up = false;
            for i in 0..self.ended_pieces.len() {
                let p = self.ended_pieces[i];
                if self.pieces[p].piece.last() >= horizon {
                    break;
                }
                if !self.settled[p] {
                    self.settled[p] = true;
                    self.pieces[p].verdict = Verdict::Unresolved;
                    decided.push(self.decision(p, t));
                    gave_up = true;
                }
            }
            if gave_up {
                self.unsettled.retain(|&p| !self.settled[p]);
            }
        }
        while let Some(&p) = self.ended_pieces.front() {
            if self.pieces[p].piece.last() >= horizon || !self.settled[p] {
                break;
            }
            self.ended_pieces.pop_front();
            self.pieces[p].piece.observations = Vec::new();
        }
        if self.forgotten >= self.params.window.max(1) {
            self.renumber();
        }
    }

    /// Drops the forgotten frames and numbers the rest from 0.
    fn renumber(&mut self) {
        let shift = self.forgotten;
        self.per_frame.drain(..shift);
        self.frame_labels.drain(..shift);
        self.version.drain(..shift);
        // The pieces that can still hold observations: open, waiting, or ended in the window.
        let mut live: Vec<usize> = self.open.values().copied().collect();
        live.extend(self.unsettled.iter().copied());
        live.extend(self.ended_pieces.iter().copied());
        live.sort_unstable();
        live.dedup();
        for p in live {
            let obs = &mut self.pieces[p].piece.observations;
            obs.retain(|o| o.0 >= shift);
            for o in obs.iter_mut() {
                o.0 -= shift;
            }
        }
        self.labeler.renumber(shift);
        self.next_anchor_try = self.next_anchor_try.saturating_sub(shift);
        self.forgotten = 0;
        self.base += shift;
    }
}
