//! The labeler against the simulator's truth on elbow, wrist and biceps takes, and the 3×2
//! sheet's start from pins: every observation's assigned marker compared with the marker that
//! produced it.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::path::Path;

use stretchcap_deform::TriMesh;
use stretchcap_label::{Corrections, Frame, LabelParams, Labeler, MarkerModel, Verdict};
use stretchcap_sensor::Layout;
use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sim::scenario::spec::ScenarioSpec;
use stretchcap_sim::{MocapEmulator, Scenario};

/// A take: frames as the labeler sees them (room positions), and each observation's true
/// marker (`None` for a ghost).
fn take(name: &str, seed: u64, seconds: f64) -> (MarkerModel, Vec<Frame>, Vec<Vec<Option<usize>>>) {
    let (model, frames, truth, _) = take_with_positions(name, seed, seconds);
    (model, frames, truth)
}

/// Like [`take`], with every marker's true room position per frame.
#[allow(clippy::type_complexity)]
fn take_with_positions(
    name: &str,
    seed: u64,
    seconds: f64,
) -> (MarkerModel, Vec<Frame>, Vec<Vec<Option<usize>>>, Vec<Vec<[f64; 3]>>) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenarios");
    let spec: ScenarioSpec = stretchcap_settings::load_toml(&dir.join(format!("{name}.toml"))).unwrap();
    let layout_path = dir.join(&spec.layout);
    let layout = Layout::from_toml(&std::fs::read_to_string(&layout_path).unwrap(), "layout").unwrap();
    let mesh = build_mesh(&layout, MeshParams::default()).unwrap();
    let s = Scenario::new(spec, &layout, mesh, seed, seconds).unwrap();
    let mut mocap = MocapEmulator::new(&s.spec.mocap, &s.mesh, &s.marker_vertices, 0, seed);
    let n = (seconds * s.spec.mocap.rate_hz) as usize;
    let (mut frames, mut truth, mut positions) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let t = mocap.next_exposure_ns() as f64 * 1e-9;
        let pose = s.pose(t);
        positions.push(s.marker_vertices.iter().map(|&v| pose.limb_to_room.apply(pose.vertices[v as usize])).collect());
        let sample = mocap.step(&pose);
        frames.push(Frame { markers: sample.observed.iter().map(|o| (o.track_id, o.position_mm)).collect() });
        truth.push(sample.observed.iter().map(|o| o.marker).collect());
    }
    let model = MarkerModel {
        mesh: TriMesh::new(s.mesh.rest.clone(), s.mesh.triangles.clone()).unwrap(),
        marker_vertices: s.marker_vertices.clone(),
        frame_markers: s.frame_markers,
    };
    (model, frames, truth, positions)
}

#[test]
fn labels_elbow_wrist_and_biceps_takes_as_the_truth_does() {
    // The biceps sheet's rest shape is rolled at the arm's radius (its layout's topology):
    // from the flat sheet, no proxy reached its far side and no start was found. Its one
    // marker on the sheet's distal edge, over the flexing elbow with no marker beyond it, is
    // 16–42 mm from its proxy in 5 of its pieces at strong flexion, and those are dropped as
    // outliers (0.95 % of the take's observations): never labeled wrong, so the floor for
    // right is lower there and the ceiling for wrong is the same.
    for (name, right_floor) in [("elbow", 99.5), ("wrist", 99.5), ("biceps", 99.0)] {
        let (model, frames, truth) = take(name, 11, 60.0);
        let mut labeler = Labeler::new(model, LabelParams::default()).unwrap();
        let labeling = labeler.label(&frames, &Corrections::default()).unwrap();
        // Every observation: the marker of its piece against the marker that made it.
        let (mut marker_obs, mut right, mut wrong, mut ghost_obs, mut ghost_assigned) =
            (0usize, 0usize, 0usize, 0usize, 0usize);
        for (t, frame) in frames.iter().enumerate() {
            for (k, &(track, _)) in frame.markers.iter().enumerate() {
                let piece =
                    labeling.frame_labels[t].iter().find(|&&(p, _)| labeling.pieces[p].piece.source_track == track);
                let got = piece.map(|&(_, m)| m);
                match truth[t][k] {
                    Some(m) => {
                        marker_obs += 1;
                        match got {
                            Some(g) if g == m => right += 1,
                            Some(_) => wrong += 1,
                            None => {}
                        }
                    }
                    None => {
                        ghost_obs += 1;
                        if got.is_some() {
                            ghost_assigned += 1;
                        }
                    }
                }
            }
        }
        for (i, p) in labeling.pieces.iter().enumerate() {
            if p.marker.is_none() {
                let (t0, _) = p.piece.observations[0];
                let k = frames[t0].markers.iter().position(|m| m.0 == p.piece.source_track).unwrap();
                if let Some(m) = truth[t0][k] {
                    eprintln!(
                        "  piece {i} (track {}, frames {}..{}, {} obs, cut {:?}) is marker {m}: {:?} at {:.1} mm over {} frames",
                        p.piece.source_track,
                        p.piece.first(),
                        p.piece.last(),
                        p.piece.observations.len(),
                        p.piece.cut,
                        p.verdict,
                        p.mean_distance_mm,
                        p.frames_used
                    );
                }
            }
        }
        let count = |v: Verdict| labeling.pieces.iter().filter(|p| p.verdict == v).count();
        let right_pct = 100.0 * right as f64 / marker_obs as f64;
        let wrong_pct = 100.0 * (wrong + ghost_assigned) as f64 / (marker_obs + ghost_obs) as f64;
        eprintln!(
            "{name}: {} pieces ({} assigned, {} outliers, {} unresolved), anchor frame {}, {} proxies; \
             {right_pct:.3} % of {marker_obs} marker observations right, {wrong} wrong, {ghost_assigned} of {ghost_obs} ghost observations assigned ({wrong_pct:.3} % wrong)",
            labeling.pieces.len(),
            count(Verdict::Assigned) + count(Verdict::FrameMarker),
            count(Verdict::Outlier),
            count(Verdict::Unresolved),
            labeling.anchor_frame,
            labeling.proxies,
        );
        assert!(right_pct >= right_floor, "{name}: {right_pct} % right");
        assert!(wrong_pct <= 0.1, "{name}: {wrong_pct} % wrong");
    }
}

#[test]
fn corrections_split_pin_and_reject_and_frames_are_kept_or_filled() {
    use stretchcap_label::corrections::{Pin, Reject, Split};
    use stretchcap_label::frames::local_frame;
    let (model, frames, _, true_positions) = take_with_positions("wrist", 4, 20.0);
    let mut labeler = Labeler::new(model, LabelParams::default()).unwrap();
    let first = labeler.label(&frames, &Corrections::default()).unwrap();
    // Three long assigned pieces of different tracks.
    let mut long: Vec<&stretchcap_label::PieceLabel> =
        first.pieces.iter().filter(|p| p.verdict == Verdict::Assigned && p.piece.observations.len() > 600).collect();
    long.sort_by_key(|p| p.piece.source_track);
    let (a, b, c) = (long[0], long[1], long[2]);
    let split_at = a.piece.first() + 300;
    // A pin is the user's word (a wrong one would mislead every proxy near it): pinning a
    // track to the marker it follows makes it `pinned`, with no proxy fitted for it.
    let pinned_marker = b.marker.unwrap();
    let corrections = Corrections {
        split: vec![Split { track: a.piece.source_track, frame: split_at }],
        pin: vec![Pin { track: b.piece.source_track, marker: pinned_marker, frame: None }],
        reject: vec![Reject { track: c.piece.source_track, frame: None }],
    };
    let again = labeler.label(&frames, &corrections).unwrap();
    let of = |track: i32| again.pieces.iter().filter(move |p| p.piece.source_track == track);
    let halves: Vec<_> = of(a.piece.source_track)
        .filter(|p| p.piece.last() >= a.piece.first() && p.piece.first() <= a.piece.last())
        .collect();
    assert_eq!(halves.len(), 2, "the split makes two pieces");
    assert_eq!(halves[1].piece.first(), split_at);
    assert!(
        halves.iter().all(|p| p.marker == a.marker),
        "both halves keep the marker: {a:?} vs {:?}",
        halves
            .iter()
            .map(|p| (p.marker, p.verdict, p.mean_distance_mm, p.piece.first(), p.piece.last()))
            .collect::<Vec<_>>()
    );
    assert!(of(b.piece.source_track).all(|p| p.verdict == Verdict::Pinned && p.marker == Some(pinned_marker)));
    assert!(of(c.piece.source_track).all(|p| p.verdict == Verdict::Rejected && p.marker.is_none()));

    // Local frames: the frame markers sit on their rest positions; a frame with a missing
    // marker is dropped, or kept with that marker filled from the proxy.
    let rest = labeler.rest_markers();
    let n = rest.len();
    let seen_in = |t: usize| -> Vec<Option<[f64; 3]>> {
        let mut seen = vec![None; n];
        for &(p, m) in &first.frame_labels[t] {
            seen[m] = frames[t].markers.iter().find(|x| x.0 == first.pieces[p].piece.source_track).map(|x| x.1);
        }
        seen
    };
    let (mut kept, mut filled_kept, mut incomplete) = (0, 0, 0);
    let mut fill_errors = Vec::new();
    for t in (0..frames.len()).step_by(40) {
        let seen = seen_in(t);
        let plain = local_frame(&mut labeler, &seen, false).unwrap();
        let full = local_frame(&mut labeler, &seen, true).unwrap();
        let missing = seen.iter().filter(|s| s.is_none()).count();
        if plain.kept {
            kept += 1;
            for &f in &labeler.model().frame_markers {
                let l = plain.local_mm[f].unwrap();
                assert!((0..3).map(|k| (l[k] - rest[f][k]).powi(2)).sum::<f64>().sqrt() < 10.0);
            }
        } else if missing > 0 {
            incomplete += 1;
            if full.kept {
                filled_kept += 1;
                assert_eq!(full.filled.iter().filter(|&&f| f).count(), missing);
                let tr = full.transform.unwrap();
                for m in (0..n).filter(|&m| full.filled[m]) {
                    let q = tr.apply(full.local_mm[m].unwrap());
                    let p = true_positions[t][m];
                    fill_errors.push(((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt());
                }
            }
        }
    }
    fill_errors.sort_by(|a, b| a.total_cmp(b));
    let mean = fill_errors.iter().sum::<f64>() / fill_errors.len().max(1) as f64;
    let p95 = fill_errors.get(fill_errors.len() * 95 / 100).copied().unwrap_or(0.0);
    eprintln!(
        "local frames: {kept} complete, {incomplete} with a missing marker, {filled_kept} of those kept by filling; filled markers {mean:.1} mm mean, {p95:.1} mm p95 from the truth ({} filled)",
        fill_errors.len()
    );
    assert!(kept > 0 && incomplete > 0);
    assert!(filled_kept * 10 >= incomplete * 8, "{filled_kept} of {incomplete} frames kept by filling");
    assert!(mean < 10.0, "filled markers {mean} mm from the truth");
}

#[test]
fn online_labels_tracks_as_they_appear() {
    use stretchcap_label::online::{OnlineLabeler, OnlineParams};
    for name in ["elbow", "wrist"] {
        let (model, frames, truth) = take(name, 11, 100.0);
        let mut online =
            OnlineLabeler::new(Labeler::new(model, LabelParams::default()).unwrap(), OnlineParams::default());
        let (mut right, mut wrong, mut marker_obs) = (0usize, 0usize, 0usize);
        let mut delays = Vec::new();
        let (mut most_frames, mut most_obs) = (0, 0);
        for (t, f) in frames.iter().enumerate() {
            for d in online.push(f).unwrap() {
                delays.push(d.at_frame - d.label.piece.first());
            }
            let (held_frames, held_obs) = online.held();
            (most_frames, most_obs) = (most_frames.max(held_frames), most_obs.max(held_obs));
            // What the live graph sees for this frame: the labels known now.
            let now = online.frame_markers(t);
            for (k, &(track, _)) in f.markers.iter().enumerate() {
                let got = now.iter().find(|x| x.0 == track).map(|x| x.1);
                if let Some(m) = truth[t][k] {
                    marker_obs += 1;
                    match got {
                        Some(g) if g == m => right += 1,
                        Some(_) => wrong += 1,
                        None => {}
                    }
                } else if got.is_some() {
                    wrong += 1;
                }
            }
        }
        delays.sort_unstable();
        let median = delays[delays.len() / 2];
        let right_pct = 100.0 * right as f64 / marker_obs as f64;
        let wrong_pct = 100.0 * wrong as f64 / marker_obs as f64;
        eprintln!(
            "{name} online: {right_pct:.2} % of marker observations labeled when they arrived, {wrong_pct:.3} % wrong; pieces decided a median {median} frames after they appeared"
        );
        // The first frames of each piece arrive before it is decided, so fewer are labeled
        // live than in a batch; none may be wrong. At the paper's 9 track breaks per marker
        // per minute and 100 Hz, a piece lasts ~650 frames and its first 24 wait: ~93 %.
        assert!(right_pct > 90.0, "{name}: {right_pct} %");
        assert!(wrong_pct <= 0.1, "{name}: {wrong_pct} % wrong");
        assert!(median <= 240, "{name}: median decision after {median} frames");
        // Bounded memory: at most two windows of frames, and about a window of observations
        // per marker, held at any time of the 10,000-frame take (100 s at 100 Hz).
        let window = OnlineParams::default().window;
        let markers = frames.iter().map(|f| f.markers.len()).max().unwrap_or(0);
        eprintln!("{name} online: at most {most_frames} frames and {most_obs} observations held");
        assert!(frames.len() > 4 * window && online.first_held_frame() > 0);
        assert!(most_frames <= 2 * window, "{name}: {most_frames} frames held");
        assert!(most_obs <= 2 * window * markers, "{name}: {most_obs} observations held");
    }
}

#[test]
fn a_take_without_an_automatic_start_is_labeled_from_three_pinned_frame_markers() {
    use stretchcap_label::corrections::Pin;
    // The 3×2 sensor's frame triangle is three cells of a regular grid: it fits the
    // sheet more than one way, so no automatic start.
    let (model, frames, truth) = take("strings", 2, 20.0);
    let mut labeler = Labeler::new(model.clone(), LabelParams::default()).unwrap();
    assert!(labeler.label(&frames, &Corrections::default()).is_err());
    // The paper's start: the three frame markers' first tracks matched by hand.
    let mut pin = Vec::new();
    for &m in &model.frame_markers {
        let (t, k) =
            (0..frames.len()).find_map(|t| truth[t].iter().position(|&x| x == Some(m)).map(|k| (t, k))).unwrap();
        pin.push(Pin { track: frames[t].markers[k].0, marker: m, frame: Some(t) });
    }
    let labeling = labeler.label(&frames, &Corrections { pin, ..Corrections::default() }).unwrap();
    let (mut right, mut wrong, mut seen) = (0usize, 0usize, 0usize);
    for (t, frame) in frames.iter().enumerate() {
        for (k, &(track, _)) in frame.markers.iter().enumerate() {
            let Some(m) = truth[t][k] else { continue };
            seen += 1;
            let got = labeling.frame_labels[t]
                .iter()
                .find(|&&(p, _)| labeling.pieces[p].piece.source_track == track)
                .map(|&(_, g)| g);
            match got {
                Some(g) if g == m => right += 1,
                Some(_) => wrong += 1,
                None => {}
            }
        }
    }
    eprintln!("3×2 from pins: {right} of {seen} marker observations right, {wrong} wrong");
    assert_eq!(wrong, 0);
    assert!(right * 2 > seen, "at least half the observations labeled: {right} of {seen}");
}

#[test]
fn online_labeling_without_an_anchor_holds_a_window_not_the_take() {
    use stretchcap_label::online::{OnlineLabeler, OnlineParams};
    // The 3×2 sensor's frame triangle fits more than one way: online, no anchor comes.
    let (model, frames, _) = take("strings", 2, 80.0);
    let params = OnlineParams::default();
    let mut online = OnlineLabeler::new(Labeler::new(model, LabelParams::default()).unwrap(), params);
    let (mut most_frames, mut most_obs, mut unresolved) = (0, 0, 0);
    for f in &frames {
        for d in online.push(f).unwrap() {
            assert_eq!(d.label.verdict, Verdict::Unresolved);
            unresolved += 1;
        }
        let (held_frames, held_obs) = online.held();
        (most_frames, most_obs) = (most_frames.max(held_frames), most_obs.max(held_obs));
    }
    let markers = frames.iter().map(|f| f.markers.len()).max().unwrap_or(0);
    eprintln!(
        "3×2 online, no anchor: {unresolved} pieces given up, at most {most_frames} frames and {most_obs} observations held"
    );
    assert!(frames.len() > 3 * params.window);
    assert!(most_frames <= 2 * params.window, "{most_frames} frames held");
    assert!(most_obs <= 2 * params.window * markers, "{most_obs} observations held");
    assert!(unresolved > 0);
}
