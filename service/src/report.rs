//! The service's numbers at one instant ([`Snapshot`]) and `/metrics` (Prometheus text
//! format) from them; `/health` is [`crate::health`].

use std::collections::BTreeMap;
use std::fmt::Write;

use stretchcap_actors::{MeterKind, StageState};

use crate::service::Service;

/// The service's numbers at one instant, for both endpoints.
pub struct Snapshot {
    /// Seconds since the service started.
    pub uptime_s: f64,
    /// The session being recorded.
    pub recording: Option<String>,
    /// Why new sessions are refused, if they are.
    pub refusal: Option<String>,
    /// Every counter: the service's own, plus those of finished sessions and the open one.
    pub counters: BTreeMap<String, f64>,
    /// Every gauge (the service's and the open session's).
    pub gauges: BTreeMap<String, f64>,
    /// Every stage's state, service and open session.
    pub stages: BTreeMap<String, StageState>,
    /// Mailbox depths of the open session's stages.
    pub queues: Vec<(String, usize)>,
    /// Seconds since each source last sent data (`None`: never).
    pub data_age_s: BTreeMap<&'static str, Option<f64>>,
    /// Sources that cannot start, with the reason.
    pub source_failures: BTreeMap<String, String>,
    /// Recorders of the open session whose writes fail now, with the error.
    pub write_errors: BTreeMap<String, String>,
    /// Why the last session's writes failed, until the disk takes writes again.
    pub write_failure: Option<String>,
    /// The control API's connections: open now, accepted in all, waits at the cap.
    pub http: (u64, u64, u64),
    /// Pushes to the lab archive, when configured.
    pub archive: Option<crate::publish::ArchiveHealth>,
}

/// Reads everything the endpoints report.
pub fn snapshot(service: &Service) -> Snapshot {
    let now = service.clock().now().0;
    let (mut counters, live) = service.totals_and_live();
    let mut gauges = BTreeMap::new();
    let mut add = |m: BTreeMap<String, (f64, MeterKind)>, counters: &mut BTreeMap<String, f64>| {
        for (k, (v, kind)) in m {
            match kind {
                MeterKind::Counter => *counters.entry(k).or_insert(0.0) += v,
                MeterKind::Gauge => {
                    gauges.insert(k, v);
                }
            }
        }
    };
    add(service.meters().typed_snapshot(), &mut counters);
    let mut stages: BTreeMap<String, StageState> =
        service.registry().snapshot().into_iter().map(|(k, s)| (k, s.state)).collect();
    let mut queues = Vec::new();
    let mut write_errors = BTreeMap::new();
    if let Some(l) = &live {
        add(l.meters.typed_snapshot(), &mut counters);
        for (k, s) in l.registry.snapshot() {
            if let Some(e) = s.write_error {
                write_errors.insert(k.clone(), e);
            }
            stages.insert(k, s.state);
        }
        queues = l.depths.read();
    }
    let age = |key: &str| gauges.get(key).map(|&t| now.saturating_sub(t as u64) as f64 * 1e-9);
    let data_age_s = [("board", age("source.board.last_data_ns")), ("mocap", age("source.mocap.last_data_ns"))]
        .into_iter()
        .collect();
    Snapshot {
        uptime_s: now as f64 * 1e-9,
        recording: live.map(|l| l.id),
        refusal: service.refusal(),
        counters,
        gauges,
        stages,
        queues,
        data_age_s,
        source_failures: service.source_failures(),
        write_errors,
        write_failure: service.write_failure(),
        http: (service.http_stats().open(), service.http_stats().accepted(), service.http_stats().saturated()),
        archive: service.archive_health(),
    }
}

/// A Prometheus label value, escaped.
fn label(v: &str) -> String {
    v.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n")
}

/// The Prometheus text exposition of `s` (and the mocap's configured presence).
pub fn prometheus(s: &Snapshot, mocap: bool) -> String {
    let mut out = String::new();
    let mut family = |name: &str, kind: &str, help: &str, samples: &[(String, f64)]| {
        let _ = writeln!(out, "# HELP {name} {help}");
        let _ = writeln!(out, "# TYPE {name} {kind}");
        for (labels, v) in samples {
            let _ = writeln!(out, "{name}{labels} {v}");
        }
    };
    let one = |v: f64| vec![(String::new(), v)];
    family("stretchcap_uptime_seconds", "gauge", "Seconds since the service started.", &one(s.uptime_s));
    family(
        "stretchcap_recording",
        "gauge",
        "1 while a session is recorded.",
        &one(if s.recording.is_some() { 1.0 } else { 0.0 }),
    );
    family(
        "stretchcap_refusing_sessions",
        "gauge",
        "1 while new sessions are refused (disk reserve, or the disk refused a write).",
        &one(if s.refusal.is_some() || s.write_failure.is_some() { 1.0 } else { 0.0 }),
    );
    family("stretchcap_http_connections", "gauge", "Control API connections open now.", &one(s.http.0 as f64));
    family(
        "stretchcap_http_connections_total",
        "counter",
        "Control API connections accepted since the service started.",
        &one(s.http.1 as f64),
    );
    family(
        "stretchcap_http_saturated_total",
        "counter",
        "Times a connection waited because the control API's connection cap was reached.",
        &one(s.http.2 as f64),
    );
    let failing: Vec<(String, f64)> = s
        .write_errors
        .iter()
        .map(|(stage, why)| (format!("{{stage=\"{}\",reason=\"{}\"}}", label(stage), label(why)), 1.0))
        .collect();
    family(
        "stretchcap_write_failing",
        "gauge",
        "1 for each recorder of the open session whose writes fail now, with the error.",
        &failing,
    );
    let failed: Vec<(String, f64)> = s
        .source_failures
        .iter()
        .map(|(src, why)| (format!("{{source=\"{}\",reason=\"{}\"}}", label(src), label(why)), 1.0))
        .collect();
    family(
        "stretchcap_source_failed",
        "gauge",
        "1 for each source that cannot start (it is retried), with the reason.",
        &failed,
    );
    let g = |k: &str| s.gauges.get(k).copied();
    let rate = |k: &str| (format!("{{source=\"{k}\"}}"), g(&format!("service.rate.{k}_hz")).unwrap_or(0.0));
    let mut rates = vec![rate("board"), rate("synced")];
    if mocap {
        rates.push(rate("mocap"));
    }
    family(
        "stretchcap_rate_hz",
        "gauge",
        "Board rounds, mocap frames and synchronized rounds per second, over the last second.",
        &rates,
    );
    let ages: Vec<(String, f64)> =
        s.data_age_s.iter().filter_map(|(k, a)| a.map(|a| (format!("{{source=\"{k}\"}}"), a))).collect();
    family("stretchcap_source_data_age_seconds", "gauge", "Seconds since the source last sent data.", &ages);
    let offsets: Vec<(String, f64)> = ["board", "mocap"]
        .iter()
        .filter_map(|src| g(&format!("clock.{src}.offset_ms")).map(|v| (format!("{{source=\"{src}\"}}"), v)))
        .collect();
    family("stretchcap_clock_offset_ms", "gauge", "Host minus device clock of each source, ms.", &offsets);
    family(
        "stretchcap_disk_free_bytes",
        "gauge",
        "Free bytes on the output disk.",
        &one(g("service.disk.free_bytes").unwrap_or(0.0)),
    );
    family(
        "stretchcap_disk_reserve_bytes",
        "gauge",
        "Free bytes kept in reserve.",
        &one(g("service.disk.reserve_bytes").unwrap_or(0.0)),
    );
    family(
        "stretchcap_recording_bytes",
        "gauge",
        "Bytes the open session has written.",
        &one(g("service.recording.bytes").unwrap_or(0.0)),
    );
    let queues: Vec<(String, f64)> =
        s.queues.iter().map(|(k, d)| (format!("{{stage=\"{}\"}}", label(k)), *d as f64)).collect();
    family("stretchcap_queue_depth", "gauge", "Messages waiting in each stage's mailbox.", &queues);
    let stages: Vec<(String, f64)> = s
        .stages
        .iter()
        .map(|(k, st)| {
            let up = if matches!(st, StageState::Running) { 1.0 } else { 0.0 };
            (format!("{{stage=\"{}\"}}", label(k)), up)
        })
        .collect();
    family("stretchcap_stage_up", "gauge", "1 while the stage runs.", &stages);
    if let Some(a) = &s.archive {
        family(
            "stretchcap_archive_pending",
            "gauge",
            "Closed sessions not yet in the lab archive.",
            &one(a.pending.len() as f64),
        );
        family(
            "stretchcap_archive_failing",
            "gauge",
            "Sessions whose last push to the archive failed (each is retried).",
            &one(a.failing.len() as f64),
        );
        family("stretchcap_archive_pushed_total", "counter", "Sessions pushed to the archive.", &one(a.pushed as f64));
        family(
            "stretchcap_archive_push_failures_total",
            "counter",
            "Failed tries to push a session to the archive.",
            &one(a.failures as f64),
        );
    }
    let counters: Vec<(String, f64)> =
        s.counters.iter().map(|(k, v)| (format!("{{meter=\"{}\"}}", label(k)), *v)).collect();
    family(
        "stretchcap_events_total",
        "counter",
        "Every counted event since the service started: data (board.rounds, mocap.frames), faults (board.drop: rejected byte runs, board.gap, source.board.lost, clock.*.jumps, mocap-ingest.drop), queue drops and waits (EDGE.drop, EDGE.backpressure), restarts (STAGE.restart).",
        &counters,
    );
    let gauges: Vec<(String, f64)> = s
        .gauges
        .iter()
        .filter(|(k, _)| !k.starts_with("service."))
        .map(|(k, v)| (format!("{{meter=\"{}\"}}", label(k)), *v))
        .collect();
    family("stretchcap_gauge", "gauge", "Every other gauge, by meter name.", &gauges);
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A snapshot with a failed stage and a failed source.
    pub(crate) fn degraded() -> Snapshot {
        Snapshot {
            uptime_s: 12.5,
            recording: Some("wrist-1".into()),
            refusal: None,
            counters: [("board.rounds".to_string(), 100.0), ("a\"b".to_string(), 1.0)].into_iter().collect(),
            gauges: [("service.rate.board_hz".to_string(), 84.6), ("clock.board.offset_ms".to_string(), -0.5)]
                .into_iter()
                .collect(),
            stages: [("board".to_string(), StageState::Running), ("labeler".to_string(), StageState::Failed)]
                .into_iter()
                .collect(),
            queues: vec![("board".into(), 3)],
            data_age_s: [("board", Some(0.1)), ("mocap", None)].into_iter().collect(),
            source_failures: [("board".to_string(), "opening the serial port /dev/x: not \"there\"".to_string())]
                .into_iter()
                .collect(),
            write_errors: BTreeMap::new(),
            write_failure: None,
            http: (1, 2, 0),
            archive: None,
        }
    }

    #[test]
    fn prometheus_text_has_types_and_escaped_labels() {
        let s = degraded();
        let text = prometheus(&s, false);
        assert!(
            text.contains("stretchcap_source_failed{source=\"board\",reason=\"opening the serial port /dev/x: not \\\"there\\\"\"} 1\n"),
            "{text}"
        );
        assert!(text.contains("# TYPE stretchcap_events_total counter\n"), "{text}");
        assert!(text.contains("stretchcap_events_total{meter=\"board.rounds\"} 100\n"), "{text}");
        assert!(text.contains("stretchcap_events_total{meter=\"a\\\"b\"} 1\n"), "{text}");
        assert!(text.contains("stretchcap_rate_hz{source=\"board\"} 84.6\n"), "{text}");
        assert!(text.contains("stretchcap_queue_depth{stage=\"board\"} 3\n"), "{text}");
        assert!(text.contains("stretchcap_stage_up{stage=\"labeler\"} 0\n"), "{text}");
        assert!(text.contains("stretchcap_clock_offset_ms{source=\"board\"} -0.5\n"), "{text}");
        assert!(!text.contains("source=\"mocap\""), "{text}");
        for line in text.lines().filter(|l| !l.starts_with('#')) {
            let (_, value) = line.rsplit_once(' ').unwrap_or(("", ""));
            assert!(value.parse::<f64>().is_ok(), "{line}");
        }
    }
}
