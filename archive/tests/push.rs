//! Sessions pushed into a local archive and read back through DataFusion: every row lands
//! once, a re-push writes nothing, pushes at once all land, bad sessions are refused by name.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::path::Path;
use std::sync::Arc;

use stretchcap_archive::{Archive, ArchiveError, json_rows, push_session, query};
use stretchcap_schemas::streams::{MocapFrame, MocapMarker};
use stretchcap_schemas::{FrameIndex, HostTimeNs};
use stretchcap_sessions::{Anchors, FlushPolicy, Session};

fn frame(i: u64) -> MocapFrame {
    MocapFrame {
        frame: FrameIndex(i),
        mocap_time_s: i as f64 / 100.0,
        transmit_time_s: i as f64 / 100.0 + 0.003,
        host_time_ns: HostTimeNs(1_000 + i * 10_000_000),
        markers: (0..3)
            .map(|m| MocapMarker {
                track_id: m,
                x_mm: i as f32,
                y_mm: m as f32,
                z_mm: 0.5,
                residual_mm: 0.1,
                labeled: true,
            })
            .collect(),
    }
}

/// A closed session `id` under `root` with `frames` mocap frames written over two segments.
fn session(root: &Path, id: &str, frames: u64, wall_origin_ns: i64) -> std::path::PathBuf {
    let dir = root.join(id);
    let anchors = Anchors { wall_origin_ns, monotonic_start_ns: 0 };
    let s = Session::create(&dir, serde_json::json!({"kind": "test"}), anchors, FlushPolicy::default()).unwrap();
    let s: Arc<Session> = s;
    let mut w = s.writer::<MocapFrame>().unwrap();
    for i in 0..frames {
        w.append(frame(i), HostTimeNs(i)).unwrap();
        if i == frames / 2 {
            w.flush().unwrap();
        }
    }
    w.close().unwrap();
    s.close(serde_json::json!({"stopped_because": "test"})).unwrap();
    dir
}

fn count(rows: &[serde_json::Value]) -> i64 {
    rows[0]["n"].as_i64().unwrap()
}

async fn sql(archive: &Archive, q: &str) -> Vec<serde_json::Value> {
    json_rows(&query(archive, q).await.unwrap()).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_lands_once_with_its_rows_units_and_catalog_row() {
    let tmp = tempfile::tempdir().unwrap();
    let archive = Archive::parse(tmp.path().join("archive").to_str().unwrap()).unwrap();
    let a = session(tmp.path(), "take-a", 40, 1_700_000_000_000_000_000);

    let first = push_session(&archive, &a, "rig-1").await.unwrap();
    assert!(!first.already_archived);
    assert_eq!(first.rows_written(), 40);
    let rows = sql(&archive, "SELECT count(*) AS n FROM mocap_frames WHERE session_id = 'take-a'").await;
    assert_eq!(count(&rows), 40);
    // Values round-trip through the Delta types (u64 host time as i64, markers as a list).
    let rows = sql(&archive, "SELECT host_time_ns, markers FROM mocap_frames ORDER BY host_time_ns LIMIT 2").await;
    assert_eq!(rows[1]["host_time_ns"], 10_001_000);
    assert_eq!(rows[1]["markers"].as_array().unwrap().len(), 3);
    let cat = sql(&archive, "SELECT session_id, rig, kind, rows_total, rows_per_stream, state FROM sessions").await;
    assert_eq!(cat.len(), 1);
    assert_eq!(cat[0]["rig"], "rig-1");
    assert_eq!(cat[0]["kind"], "test");
    assert_eq!(cat[0]["rows_total"], 40);
    assert_eq!(cat[0]["state"], "closed");
    let per: serde_json::Value = serde_json::from_str(cat[0]["rows_per_stream"].as_str().unwrap()).unwrap();
    assert_eq!(per["mocap_frames"], 40);

    // The table carries the stream's schema metadata.
    let config = stretchcap_archive::table::configuration(&archive, "mocap_frames").await.unwrap().unwrap();
    assert_eq!(config.get("stretchcap.schema").map(String::as_str), Some("mocap_frames"));
    assert!(config.contains_key("stretchcap.schema_version"), "{config:?}");
    assert!(config.keys().any(|k| k.starts_with("stretchcap.unit.")), "{config:?}");

    // Pushed again: nothing written, the rows are there once.
    let again = push_session(&archive, &a, "rig-1").await.unwrap();
    assert!(again.already_archived);
    assert_eq!(again.rows_written(), 0);
    assert_eq!(count(&sql(&archive, "SELECT count(*) AS n FROM mocap_frames").await), 40);
    assert_eq!(count(&sql(&archive, "SELECT count(*) AS n FROM sessions").await), 1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pushes_at_once_all_land_and_the_same_session_twice_at_once_lands_once() {
    let tmp = tempfile::tempdir().unwrap();
    let archive = Archive::parse(tmp.path().join("archive").to_str().unwrap()).unwrap();
    let dirs: Vec<_> = (0..4)
        .map(|i| session(tmp.path(), &format!("take-{i}"), 10 + i, 1_700_000_000_000_000_000 + i as i64))
        .collect();
    // Each push opens its own view of the log, as another process would.
    let mut tasks = Vec::new();
    for d in dirs.iter().chain([&dirs[0], &dirs[0]]) {
        let (archive, d) = (archive.clone(), d.clone());
        tasks.push(tokio::spawn(async move { push_session(&archive, &d, "rig").await }));
    }
    for t in tasks {
        t.await.unwrap().unwrap();
    }
    let rows =
        sql(&archive, "SELECT session_id, count(*) AS n FROM mocap_frames GROUP BY session_id ORDER BY session_id")
            .await;
    let got: Vec<(String, i64)> =
        rows.iter().map(|r| (r["session_id"].as_str().unwrap().to_string(), r["n"].as_i64().unwrap())).collect();
    assert_eq!(got, vec![("take-0".into(), 10), ("take-1".into(), 11), ("take-2".into(), 12), ("take-3".into(), 13)]);
    assert_eq!(count(&sql(&archive, "SELECT count(*) AS n FROM sessions").await), 4);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_open_session_is_refused_by_name_and_left_as_it_is() {
    let tmp = tempfile::tempdir().unwrap();
    let archive = Archive::parse(tmp.path().join("archive").to_str().unwrap()).unwrap();
    let dir = tmp.path().join("open-take");
    let anchors = Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 };
    let s = Session::create(&dir, serde_json::json!({}), anchors, FlushPolicy::default()).unwrap();
    let mut w = s.writer::<MocapFrame>().unwrap();
    w.append(frame(0), HostTimeNs(0)).unwrap();
    w.flush().unwrap();
    let before = std::fs::read(dir.join("manifest.json")).unwrap();
    let e = push_session(&archive, &dir, "rig").await.unwrap_err();
    assert!(matches!(e, ArchiveError::Session { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("open-take") && msg.contains("is open"), "{msg}");
    assert_eq!(std::fs::read(dir.join("manifest.json")).unwrap(), before, "the session is only read");
    drop(w);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_session_under_an_archived_id_is_refused_not_dropped() {
    let tmp = tempfile::tempdir().unwrap();
    let archive = Archive::parse(tmp.path().join("archive").to_str().unwrap()).unwrap();
    let first = session(&tmp.path().join("rig-a"), "train", 10, 1_700_000_000_000_000_000);
    let other = session(&tmp.path().join("rig-b"), "train", 12, 1_700_000_999_000_000_000);
    push_session(&archive, &first, "a").await.unwrap();
    let e = push_session(&archive, &other, "b").await.unwrap_err().to_string();
    assert!(e.contains("another session with the id `train`"), "{e}");
    assert_eq!(count(&sql(&archive, "SELECT count(*) AS n FROM mocap_frames").await), 10);
}
