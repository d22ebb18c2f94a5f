//! The session store against known answers: round trips, flush policy, recovery, corruption.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::path::Path;
use std::sync::Arc;

use stretchcap_schemas::streams::{MocapFrame, MocapMarker, PipelineEvent};
use stretchcap_schemas::{FrameIndex, HostTimeNs, SCHEMA_VERSION_KEY, StreamRecord, schema_of, to_batch};
use stretchcap_sessions::{
    Anchors, FlushPolicy, Session, SessionError, SessionState, StreamReader, inspect, list_segments,
};

fn frame(i: u64) -> MocapFrame {
    MocapFrame {
        frame: FrameIndex(i),
        mocap_time_s: i as f64 / 240.0,
        transmit_time_s: i as f64 / 240.0 + 0.003,
        host_time_ns: HostTimeNs(1_000 + i * 4_166_667),
        markers: (0..21)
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

fn anchors() -> Anchors {
    Anchors { wall_origin_ns: 1_700_000_000_000_000_000, monotonic_start_ns: 0 }
}

fn new_session(dir: &Path, policy: FlushPolicy) -> Arc<Session> {
    match Session::create(dir, serde_json::json!({"test": true}), anchors(), policy) {
        Ok(s) => s,
        Err(e) => panic!("create: {e}"),
    }
}

fn ok<T, E: std::fmt::Display>(r: Result<T, E>) -> T {
    match r {
        Ok(v) => v,
        Err(e) => panic!("{e}"),
    }
}

fn copy_dir(from: &Path, to: &Path) {
    ok(std::fs::create_dir_all(to));
    for entry in ok(std::fs::read_dir(from)) {
        let entry = ok(entry);
        let target = to.join(entry.file_name());
        if entry.path().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            ok(std::fs::copy(entry.path(), target));
        }
    }
}

#[test]
fn rows_roundtrip_across_segments_in_order() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    let session =
        new_session(&dir, FlushPolicy { rows: 10, interval_ms: 100, segment_rows: 25, ..FlushPolicy::default() });
    let mut w = ok(session.writer::<MocapFrame>());
    for i in 0..103 {
        ok(w.append(frame(i), HostTimeNs(i)));
    }
    let stats = ok(w.close());
    assert_eq!(stats.accepted_rows, 103);
    assert_eq!(stats.durable_rows, 103);
    ok(session.close(serde_json::json!({"ok": true})));
    drop(session);

    // 30-row WALs (3 flushes of 10 ≥ 25) give segments of 30, 30, 30, 13.
    let segments = ok(list_segments(&dir, MocapFrame::STREAM));
    assert_eq!(segments.len(), 4);
    let rows = ok(ok(StreamReader::<MocapFrame>::open(&dir)).read_all());
    assert_eq!(rows.len(), 103);
    assert!(rows.iter().enumerate().all(|(i, r)| r == &frame(i as u64)));

    let summary = ok(inspect(&dir));
    assert_eq!(summary.state, SessionState::Closed);
    assert_eq!(summary.recovered_rows, 0);
    let s = &summary.streams[0];
    assert_eq!((s.name.as_str(), s.rows, s.segments), ("mocap_frames", 103, 4));
    assert_eq!(s.first_ns, Some(frame(0).host_time_ns.0));
    assert_eq!(s.last_ns, Some(frame(102).host_time_ns.0));
    assert_eq!(s.schema_version, Some(2));
}

#[test]
fn a_wal_becomes_a_segment_at_its_byte_bound_before_its_row_bound() {
    use stretchcap_schemas::streams::RawDatagram;
    use stretchcap_sessions::SEGMENT_BYTES;
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    // 64 KiB rows, flushed 16 at a time: 1 MiB a flush, far below the row bound.
    let session = new_session(
        &dir,
        FlushPolicy { rows: 16, interval_ms: 100_000, segment_rows: 1_000_000, ..FlushPolicy::default() },
    );
    let row =
        |i: u64| RawDatagram { host_time_ns: HostTimeNs(i), seq: i, source: "a".into(), bytes: vec![i as u8; 1 << 16] };
    let mut w = ok(session.writer::<RawDatagram>());
    let rows = 16 * (SEGMENT_BYTES >> 20) * 2 + 3;
    for i in 0..rows {
        ok(w.append(row(i), HostTimeNs(i)));
    }
    let stats = ok(w.close());
    ok(session.close(serde_json::json!({"ok": true})));
    // Each WAL reaches 16 MiB at its 16th flush (the rows' bytes alone are 16 MiB, its
    // header and the other columns put it past): segments of 256, 256 and the 3 rows left.
    let segments = ok(list_segments(&dir, RawDatagram::STREAM));
    assert_eq!((stats.segments, segments.len()), (3, 3), "{segments:?}");
    let back = ok(ok(StreamReader::<RawDatagram>::open(&dir)).read_all());
    assert_eq!(back.len() as u64, rows);
    assert!(back.iter().enumerate().all(|(i, r)| r == &row(i as u64)));
}

#[test]
fn a_large_segment_is_written_in_bounded_row_groups_and_reads_back_in_order() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    let rows = 2 * stretchcap_sessions::ROW_GROUP_ROWS as u64 + 1_000;
    let session = new_session(
        &dir,
        FlushPolicy { rows: 1_000, interval_ms: 100_000, segment_rows: rows, ..FlushPolicy::default() },
    );
    let mut w = ok(session.writer::<MocapFrame>());
    for i in 0..rows {
        ok(w.append(frame(i), HostTimeNs(i)));
    }
    ok(w.close());
    ok(session.close(serde_json::json!({"ok": true})));
    drop(session);

    // One WAL of 34 batches, streamed into one segment of three row groups.
    let segments = ok(list_segments(&dir, MocapFrame::STREAM));
    assert_eq!(segments.len(), 1);
    let file = ok(std::fs::File::open(&segments[0].path));
    let meta = ok(parquet::file::reader::SerializedFileReader::new(file));
    let groups: Vec<i64> =
        parquet::file::reader::FileReader::metadata(&meta).row_groups().iter().map(|g| g.num_rows()).collect();
    assert_eq!(groups, vec![16_384, 16_384, 1_000]);
    let back = ok(ok(StreamReader::<MocapFrame>::open(&dir)).read_all());
    assert_eq!(back.len() as u64, rows);
    assert!(back.iter().enumerate().all(|(i, r)| r == &frame(i as u64)));
}

#[test]
fn a_segment_footer_names_its_schema_and_units_for_readers_without_arrow() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    let session = new_session(&dir, FlushPolicy::default());
    let mut w = ok(session.writer::<MocapFrame>());
    ok(w.append(frame(0), HostTimeNs(0)));
    ok(w.close());
    ok(session.close(serde_json::json!({"ok": true})));
    drop(session);

    let segments = ok(list_segments(&dir, MocapFrame::STREAM));
    let file = ok(std::fs::File::open(&segments[0].path));
    let reader = ok(parquet::file::reader::SerializedFileReader::new(file));
    let kv: std::collections::BTreeMap<String, String> = parquet::file::reader::FileReader::metadata(&reader)
        .file_metadata()
        .key_value_metadata()
        .into_iter()
        .flatten()
        .map(|e| (e.key.clone(), e.value.clone().unwrap_or_default()))
        .collect();
    assert_eq!(kv.get("stretchcap.schema").map(String::as_str), Some("mocap_frames"));
    assert_eq!(kv.get("stretchcap.schema_version"), Some(&MocapFrame::VERSION.to_string()));
    assert_eq!(kv.get("stretchcap.time_column").map(String::as_str), Some("host_time_ns"));
    assert_eq!(kv.get("stretchcap.unit.host_time_ns").map(String::as_str), Some("ns"));
    assert_eq!(kv.get("stretchcap.unit.mocap_time_s").map(String::as_str), Some("s"));
    assert_eq!(kv.get("stretchcap.unit.markers.x_mm").map(String::as_str), Some("mm"));
    assert!(kv.contains_key("ARROW:schema"), "the Arrow schema is kept: {:?}", kv.keys());
    assert!(!kv.contains_key("stretchcap.unit.frame"), "a unitless column has no unit entry");
}

#[test]
fn flush_by_rows_and_by_interval() {
    let tmp = ok(tempfile::tempdir());
    let session = new_session(
        &tmp.path().join("s"),
        FlushPolicy { rows: 5, interval_ms: 100, segment_rows: 1000, ..FlushPolicy::default() },
    );
    let mut w = ok(session.writer::<MocapFrame>());
    let ms = 1_000_000;
    // Four rows within 100 ms: nothing flushed yet.
    for i in 0..4 {
        assert_eq!(ok(w.append(frame(i), HostTimeNs(i * 10 * ms))), None);
    }
    // The fifth row fills the row budget.
    assert_eq!(ok(w.append(frame(4), HostTimeNs(40 * ms))).map(|r| r.rows), Some(5));
    // One row, then the clock passes 100 ms: tick flushes it.
    assert_eq!(ok(w.append(frame(5), HostTimeNs(50 * ms))), None);
    assert_eq!(ok(w.tick(HostTimeNs(149 * ms))), None);
    let report = ok(w.tick(HostTimeNs(150 * ms)));
    assert_eq!(report.map(|r| (r.rows, r.durable_rows)), Some((1, 6)));
}

#[test]
fn a_second_writer_of_a_stream_is_refused() {
    let tmp = ok(tempfile::tempdir());
    let session = new_session(&tmp.path().join("s"), FlushPolicy::default());
    let _w = ok(session.writer::<MocapFrame>());
    assert!(matches!(session.writer::<MocapFrame>(), Err(SessionError::Busy { .. })));
    assert!(session.writer::<PipelineEvent>().is_ok());
}

/// A rig's further board records its streams beside the first board's, under the kind's
/// schema: each reads back its own rows, each has its own single writer, `inspect` lists
/// both, and a name of another kind or an unsafe one is refused before anything is made.
#[test]
fn streams_of_one_kind_under_two_names_are_written_and_read_apart() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    let second = stretchcap_schemas::board_stream(MocapFrame::STREAM, 1);
    {
        let session = new_session(&dir, FlushPolicy::default());
        let mut first = ok(session.writer::<MocapFrame>());
        let mut other = ok(session.named_writer::<MocapFrame>(&second));
        assert!(matches!(session.named_writer::<MocapFrame>(&second), Err(SessionError::Busy { .. })));
        for i in 0..5 {
            ok(first.append(frame(i), HostTimeNs(i)));
            ok(other.append(frame(100 + i), HostTimeNs(i)));
        }
        ok(first.close());
        ok(other.close());
        for bad in ["pipeline_events.board1", "mocap_frames./x", "mocap_frames.B1", "mocap_framesx"] {
            match session.named_writer::<MocapFrame>(bad) {
                Err(SessionError::StreamName { detail, .. }) => assert!(detail.contains(bad), "{detail}"),
                other => panic!("{bad}: {other:?}"),
            }
            assert!(!dir.join("streams").join(bad).exists(), "{bad}");
        }
        ok(session.close(serde_json::json!({})));
    }
    let first = ok(ok(StreamReader::<MocapFrame>::open(&dir)).read_all());
    let other = ok(ok(StreamReader::<MocapFrame>::open_named(&dir, &second)).read_all());
    assert_eq!(first, (0..5).map(frame).collect::<Vec<_>>());
    assert_eq!(other, (100..105).map(frame).collect::<Vec<_>>());
    assert!(StreamReader::<PipelineEvent>::open_named(&dir, &second).is_err());
    let summary = ok(inspect(&dir));
    let names: Vec<&str> = summary.streams.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["mocap_frames", "mocap_frames.board1"]);
    assert!(summary.streams.iter().all(|s| s.rows == 5 && s.schema_version == Some(MocapFrame::VERSION)));
}

#[test]
fn another_process_cannot_open_a_session_being_written() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    let _session = new_session(&dir, FlushPolicy::default());
    assert!(matches!(Session::open(&dir, FlushPolicy::default()), Err(SessionError::Busy { .. })));
    // inspect still works, read-only.
    assert!(ok(inspect(&dir)).busy);
}

/// Writes 3 flushed batches of 10 rows, then snapshots the directory as a crash would leave it.
fn crashed_copy(tmp: &Path) -> std::path::PathBuf {
    let dir = tmp.join("live");
    let session =
        new_session(&dir, FlushPolicy { rows: 10, interval_ms: 100, segment_rows: 1000, ..FlushPolicy::default() });
    let mut w = ok(session.writer::<MocapFrame>());
    for i in 0..35 {
        ok(w.append(frame(i), HostTimeNs(i)));
    }
    assert_eq!(w.pending_rows(), 5);
    let crashed = tmp.join("crashed");
    copy_dir(&dir, &crashed);
    crashed
}

#[test]
fn recovery_restores_every_flushed_row_after_a_crash() {
    let tmp = ok(tempfile::tempdir());
    let crashed = crashed_copy(tmp.path());
    let (session, report) = ok(Session::open(&crashed, FlushPolicy::default()));
    assert_eq!(report.recovered_rows(), 30);
    assert_eq!(report.wals.len(), 1);
    assert_eq!(report.wals[0].discarded_bytes, 0);
    assert_eq!(session.manifest().recoveries.len(), 1);
    drop(session);
    let rows = ok(ok(StreamReader::<MocapFrame>::open(&crashed)).read_all());
    assert_eq!(rows, (0..30).map(frame).collect::<Vec<_>>());
    // A second open finds nothing more to do.
    let (_s, again) = ok(Session::open(&crashed, FlushPolicy::default()));
    assert!(again.is_empty());
}

#[test]
fn truncated_wal_keeps_intact_batches_and_names_the_file() {
    let tmp = ok(tempfile::tempdir());
    let crashed = crashed_copy(tmp.path());
    let wal = crashed.join("streams/mocap_frames/wal-000001.arrows");
    let len = ok(std::fs::metadata(&wal)).len();
    ok(ok(std::fs::OpenOptions::new().write(true).open(&wal)).set_len(len - 100));
    let summary = ok(inspect(&crashed));
    assert_eq!(summary.recovered_rows, 20, "the torn third batch is dropped, the first two kept");
    let w = &summary.recovery.wals[0];
    assert_eq!(w.file, "wal-000001.arrows");
    assert!(w.discarded_bytes > 0);
    assert!(w.reason.is_some());
    assert!(w.quarantined.as_deref().is_some_and(|q| q.contains("quarantine")));
    assert_eq!(summary.streams[0].rows, 20);
}

#[test]
fn wal_with_a_garbage_header_is_quarantined_not_fatal() {
    let tmp = ok(tempfile::tempdir());
    let crashed = crashed_copy(tmp.path());
    let wal = crashed.join("streams/mocap_frames/wal-000001.arrows");
    ok(std::fs::write(&wal, b"this is not arrow at all"));
    let summary = ok(inspect(&crashed));
    assert_eq!(summary.recovered_rows, 0);
    let w = &summary.recovery.wals[0];
    assert!(w.reason.as_deref().is_some_and(|r| r.contains("header unreadable")), "{w:?}");
    assert!(crashed.join("streams/mocap_frames/quarantine/wal-000001.arrows").exists());
}

#[test]
fn corrupt_segment_is_named_and_other_segments_stay_readable() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    let session =
        new_session(&dir, FlushPolicy { rows: 10, interval_ms: 100, segment_rows: 10, ..FlushPolicy::default() });
    let mut w = ok(session.writer::<MocapFrame>());
    for i in 0..30 {
        ok(w.append(frame(i), HostTimeNs(i)));
    }
    ok(w.close());
    drop(session);
    let segments = ok(list_segments(&dir, MocapFrame::STREAM));
    assert_eq!(segments.len(), 3);
    // Damage the middle segment's footer.
    let bad = &segments[1].path;
    let len = ok(std::fs::metadata(bad)).len();
    ok(ok(std::fs::OpenOptions::new().write(true).open(bad)).set_len(len - 12));

    let summary = ok(inspect(&dir));
    let s = &summary.streams[0];
    assert_eq!((s.rows, s.segments), (20, 2));
    assert_eq!(s.broken_segments.len(), 1);
    assert!(s.broken_segments[0].contains("seg-000002.parquet"), "{}", s.broken_segments[0]);

    let mut rows = Vec::new();
    let mut errors = Vec::new();
    for batch in ok(StreamReader::<MocapFrame>::open(&dir)) {
        match batch {
            Ok(b) => rows.extend(b),
            Err(e) => errors.push(e.to_string()),
        }
    }
    assert_eq!(errors.len(), 1);
    assert!(errors[0].contains("seg-000002.parquet") && errors[0].contains("corrupt"), "{}", errors[0]);
    let expected: Vec<_> = (0..10).chain(20..30).map(frame).collect();
    assert_eq!(rows, expected);
}

#[test]
fn newer_schema_version_is_refused_naming_stream_file_and_versions() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    let session = new_session(&dir, FlushPolicy::default());
    let mut w = ok(session.writer::<MocapFrame>());
    ok(w.append(frame(0), HostTimeNs(0)));
    ok(w.close());
    drop(session);
    // Rewrite the segment as if a future build had written the next version.
    let seg = ok(list_segments(&dir, MocapFrame::STREAM)).remove(0).path;
    let mut schema = (*schema_of::<MocapFrame>()).clone();
    let next = (MocapFrame::VERSION + 1).to_string();
    schema.metadata.insert(SCHEMA_VERSION_KEY.to_string(), next.clone());
    let columns = ok(to_batch(&[frame(0)])).columns().to_vec();
    let batch = ok(arrow::record_batch::RecordBatch::try_new(Arc::new(schema.clone()), columns));
    let file = ok(std::fs::File::create(&seg));
    let mut writer = ok(parquet::arrow::ArrowWriter::try_new(file, Arc::new(schema), None));
    ok(writer.write(&batch));
    ok(writer.close());

    let err = match ok(StreamReader::<MocapFrame>::open(&dir)).read_all() {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a newer schema was read"),
    };
    assert!(err.contains("mocap_frames"), "{err}");
    assert!(err.contains("seg-000001.parquet"), "{err}");
    let current = format!("up to {}", MocapFrame::VERSION);
    assert!(err.contains(&format!("version {next}")) && err.contains(&current), "{err}");
}

#[test]
fn dropping_a_writer_makes_buffered_rows_durable() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    {
        let session = new_session(
            &dir,
            FlushPolicy { rows: 1000, interval_ms: 10_000, segment_rows: 1000, ..FlushPolicy::default() },
        );
        let mut w = ok(session.writer::<MocapFrame>());
        for i in 0..7 {
            ok(w.append(frame(i), HostTimeNs(i)));
        }
        // e.g. a stage panicking: the writer is dropped, not closed.
    }
    let summary = ok(inspect(&dir));
    assert_eq!(summary.recovered_rows, 7);
    assert_eq!(summary.streams[0].rows, 7);
}

/// A full WAL compacts on a thread of its own while the writer goes on into the next; a
/// writer dropped (not closed) right after a rotation waits for it, so the segment is whole
/// when the stream's lease is released, and the rows after it are in the next WAL.
#[test]
fn a_writer_dropped_during_a_compaction_leaves_the_segment_whole_and_the_rest_in_its_log() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    {
        let session = new_session(
            &dir,
            FlushPolicy { rows: 10, interval_ms: 100_000, segment_rows: 20, ..FlushPolicy::default() },
        );
        let mut w = ok(session.writer::<MocapFrame>());
        for i in 0..25 {
            ok(w.append(frame(i), HostTimeNs(i)));
        }
        assert_eq!(w.pending_rows(), 5);
    }
    let segments = ok(list_segments(&dir, MocapFrame::STREAM));
    assert_eq!(segments.len(), 1, "{segments:?}");
    let first = ok(ok(StreamReader::<MocapFrame>::open(&dir)).read_all());
    assert_eq!(first, (0..20).map(frame).collect::<Vec<_>>());
    let summary = ok(inspect(&dir));
    assert_eq!(summary.recovered_rows, 5);
    assert_eq!(summary.streams[0].rows, 25);
    let all = ok(ok(StreamReader::<MocapFrame>::open(&dir)).read_all());
    assert_eq!(all, (0..25).map(frame).collect::<Vec<_>>());
}

#[test]
fn newer_manifest_format_is_refused() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    drop(new_session(&dir, FlushPolicy::default()));
    let path = dir.join("manifest.json");
    let text = ok(std::fs::read_to_string(&path)).replace("\"format_version\": 1", "\"format_version\": 9");
    ok(std::fs::write(&path, text));
    let err = match inspect(&dir) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    };
    assert!(err.contains("manifest.json") && err.contains("version 9"), "{err}");
}

#[test]
fn a_derived_stream_can_be_removed_and_made_again() {
    let tmp = tempfile::tempdir().unwrap();
    let s = new_session(&tmp.path().join("s"), FlushPolicy::default());
    let mut w = s.writer::<MocapFrame>().unwrap();
    w.append(frame(0), HostTimeNs(0)).unwrap();
    assert!(s.remove_stream(MocapFrame::STREAM).is_err(), "refused while written");
    w.close().unwrap();
    assert!(s.remove_stream(MocapFrame::STREAM).unwrap());
    assert!(!s.manifest().streams.contains_key(MocapFrame::STREAM));
    let mut w = s.writer::<MocapFrame>().unwrap();
    w.append(frame(5), HostTimeNs(0)).unwrap();
    w.close().unwrap();
    let rows = StreamReader::<MocapFrame>::open(s.dir()).unwrap().read_all().unwrap();
    assert_eq!(rows.iter().map(|f| f.frame.0).collect::<Vec<_>>(), vec![5]);
    assert!(!s.remove_stream("no_such_stream").unwrap());
}

#[test]
fn a_stream_set_aside_comes_back_if_its_replacement_fails_and_goes_if_it_succeeds() {
    let tmp = ok(tempfile::tempdir());
    let dir = tmp.path().join("s");
    let session = new_session(&dir, FlushPolicy::default());
    let write = |range: std::ops::Range<u64>| {
        let mut w = ok(session.writer::<MocapFrame>());
        for i in range {
            ok(w.append(frame(i), HostTimeNs(i)));
        }
        ok(w.close());
    };
    let read = || ok(ok(StreamReader::<MocapFrame>::open(&dir)).read_all()).len();
    write(0..40);
    assert!(ok(session.set_aside_stream("nothing_here")).is_none());

    // A replacement that fails half-way: the old rows come back.
    let aside = ok(session.set_aside_stream(MocapFrame::STREAM)).expect("the stream exists");
    assert!(!ok(stretchcap_sessions::stream_names(&dir)).contains(MocapFrame::STREAM));
    write(100..107);
    ok(session.restore_stream(aside));
    assert_eq!(read(), 40);
    assert!(ok(stretchcap_sessions::Manifest::read(&dir)).streams.contains_key(MocapFrame::STREAM));

    // A replacement that succeeds: the new rows stay and the old ones are gone.
    let aside = ok(session.set_aside_stream(MocapFrame::STREAM)).expect("the stream exists");
    write(200..210);
    ok(session.discard_set_aside(aside));
    assert_eq!(read(), 10);
    assert!(!dir.join(stretchcap_sessions::REPLACED_DIR).exists());
}
