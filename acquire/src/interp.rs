//! Mocap tracks sampled at an arbitrary instant: each track's position interpolated
//! linearly between the two frames around the instant, only where the track is seen in
//! both (never extrapolated, never bridged over a gap).

use std::collections::VecDeque;

/// `(track id, position mm)` of the markers of one frame.
pub type Markers = Vec<(i32, [f32; 3])>;

/// Markers at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Interpolated {
    /// `(track id, position mm)` of every track seen on both sides of the instant.
    pub markers: Markers,
    /// Tracks seen on one side only (so left out).
    pub one_sided: usize,
}

/// Recent mocap frames on the host timeline.
#[derive(Clone, Debug, Default)]
pub struct TrackBuffer {
    frames: VecDeque<(u64, Markers)>,
    horizon_ns: u64,
    max_gap_ns: u64,
}

impl TrackBuffer {
    /// A buffer keeping `horizon_ns` of frames; two frames further apart than `max_gap_ns`
    /// (a dropped packet or more) are not interpolated between.
    pub fn new(horizon_ns: u64, max_gap_ns: u64) -> TrackBuffer {
        TrackBuffer { frames: VecDeque::new(), horizon_ns, max_gap_ns }
    }

    /// Adds a frame exposed at host time `t_ns` (frames may come slightly out of order).
    pub fn push(&mut self, t_ns: u64, mut markers: Markers) {
        markers.sort_by_key(|m| m.0);
        let at = self.frames.partition_point(|f| f.0 < t_ns);
        if self.frames.get(at).is_some_and(|f| f.0 == t_ns) {
            return; // a duplicate
        }
        self.frames.insert(at, (t_ns, markers));
        let newest = self.frames.back().map_or(0, |f| f.0);
        while self.frames.front().is_some_and(|f| f.0 + self.horizon_ns < newest) {
            self.frames.pop_front();
        }
    }

    /// The newest frame's time.
    pub fn newest_ns(&self) -> Option<u64> {
        self.frames.back().map(|f| f.0)
    }

    /// The markers at `t_ns`, or `None` when no two frames close enough enclose it.
    pub fn sample(&self, t_ns: u64) -> Option<Interpolated> {
        let i = self.frames.partition_point(|f| f.0 <= t_ns);
        let (a, b) = (self.frames.get(i.checked_sub(1)?)?, self.frames.get(i)?);
        if b.0 - a.0 > self.max_gap_ns {
            return None;
        }
        let u = (t_ns - a.0) as f64 / (b.0 - a.0) as f64;
        let mut markers = Vec::new();
        let mut one_sided = 0;
        let (mut j, mut k) = (0, 0);
        while j < a.1.len() || k < b.1.len() {
            match (a.1.get(j), b.1.get(k)) {
                (Some(p), Some(q)) if p.0 == q.0 => {
                    let lerp = |x: f32, y: f32| (f64::from(x) + u * (f64::from(y) - f64::from(x))) as f32;
                    markers.push((p.0, [lerp(p.1[0], q.1[0]), lerp(p.1[1], q.1[1]), lerp(p.1[2], q.1[2])]));
                    j += 1;
                    k += 1;
                }
                (Some(p), Some(q)) if p.0 < q.0 => {
                    one_sided += 1;
                    j += 1;
                }
                (Some(_), Some(_)) | (None, Some(_)) => {
                    one_sided += 1;
                    k += 1;
                }
                (Some(_), None) => {
                    one_sided += 1;
                    j += 1;
                }
                (None, None) => break,
            }
        }
        Some(Interpolated { markers, one_sided })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_only_tracks_seen_on_both_sides() {
        let mut b = TrackBuffer::new(1_000_000_000, 10_000_000);
        b.push(0, vec![(1, [0.0, 0.0, 0.0]), (2, [5.0, 5.0, 5.0])]);
        b.push(4_000_000, vec![(1, [4.0, 8.0, -4.0]), (3, [1.0, 1.0, 1.0])]);
        let s = b.sample(1_000_000).unwrap();
        assert_eq!(s.markers, vec![(1, [1.0, 2.0, -1.0])]);
        assert_eq!(s.one_sided, 2);
        assert!(b.sample(5_000_000).is_none(), "never extrapolated");
        b.push(30_000_000, vec![(1, [0.0; 3])]);
        assert!(b.sample(10_000_000).is_none(), "not bridged over a gap");
        b.push(4_000_000, vec![(9, [0.0; 3])]);
        assert_eq!(b.sample(1_000_000).unwrap().markers.len(), 1, "a duplicate frame is ignored");
    }
}
