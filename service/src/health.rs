//! `/health`: the service's state as a typed document (its OpenAPI schema comes from these
//! types), `ok` or `degraded`, read from a [`Snapshot`].

use std::collections::BTreeMap;

use serde::Serialize;
use stretchcap_actors::StageState;
use utoipa::ToSchema;

use crate::report::Snapshot;

/// How long a source may send nothing before health calls it stale, s.
pub const STALE_AFTER_S: f64 = 5.0;

/// `ok`, or `degraded` (answered with `503`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Every stage running, every source sending, the disk taking writes.
    Ok,
    /// Something of the above is not so; the rest of the document says what.
    Degraded,
}

/// The service's health.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Health {
    /// `ok` or `degraded`.
    pub status: Status,
    /// Seconds since the service started.
    pub uptime_s: f64,
    /// The id of the session being recorded.
    pub recording: Option<String>,
    /// Why new sessions are refused (the disk reserve, a write failure), if they are.
    pub refusing_sessions: Option<String>,
    /// Recorders of the open session whose writes fail now, with the error.
    pub write_errors: BTreeMap<String, String>,
    /// Why the last session's writes failed, until the disk takes writes again.
    pub write_failure: Option<String>,
    /// Every stage's state, of the service and of the open session.
    pub stages: BTreeMap<String, StageState>,
    /// The stages that failed for good.
    pub failed_stages: Vec<String>,
    /// The board and the mocap.
    pub sources: Sources,
    /// Sources that sent nothing for more than 5 s (the mocap only when configured).
    pub stale_sources: Vec<String>,
    /// Sources that cannot start (see `sources.*.failed` for why).
    pub failed_sources: Vec<String>,
    /// The synchronizer's clock offsets of each source against the host, ms.
    pub sync_offset_ms: SyncOffsets,
    /// The output folder's disk.
    pub disk: Disk,
    /// Pushes to the lab archive (`[archive]`; absent without it). A failing archive does
    /// not make the service degraded: sessions stay on the local disk and are pushed when
    /// it comes back.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub archive: Option<crate::publish::ArchiveHealth>,
}

/// Both sources.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Sources {
    /// The board's serial port.
    pub board: BoardHealth,
    /// The NatNet client.
    pub mocap: MocapHealth,
}

/// The board's serial source.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct BoardHealth {
    /// Whether the serial port is open.
    pub connected: bool,
    /// Why it cannot start, while it cannot.
    pub failed: Option<String>,
    /// Seconds since it last sent data (null: never).
    pub last_data_age_s: Option<f64>,
}

/// The NatNet source.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MocapHealth {
    /// Whether the lab config has a mocap.
    pub configured: bool,
    /// Why it cannot start, while it cannot.
    pub failed: Option<String>,
    /// Seconds since it last sent data (null: never).
    pub last_data_age_s: Option<f64>,
    /// SERVERINFO answers received (one per connection, or reconnection after silence).
    pub announcements: f64,
}

/// Clock offsets, ms (null: no estimate yet).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SyncOffsets {
    /// The board's.
    pub board: Option<f64>,
    /// The mocap's.
    pub mocap: Option<f64>,
}

/// The output folder's disk, bytes (null: not measured yet).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Disk {
    /// Free space.
    pub free_bytes: Option<f64>,
    /// The reserve below which no session starts and the open one closes.
    pub reserve_bytes: Option<f64>,
}

/// The health document of `s`; `mocap` says whether a mocap is configured.
pub fn health(s: &Snapshot, mocap: bool) -> Health {
    let failed_stages: Vec<String> =
        s.stages.iter().filter(|(_, st)| **st == StageState::Failed).map(|(k, _)| k.clone()).collect();
    let stale = |src: &str| s.data_age_s.get(src).copied().flatten().is_none_or(|a| a > STALE_AFTER_S);
    let stale_sources: Vec<String> = ["board", "mocap"]
        .into_iter()
        .filter(|src| (*src == "board" || mocap) && stale(src))
        .map(String::from)
        .collect();
    let ok = failed_stages.is_empty()
        && stale_sources.is_empty()
        && s.refusal.is_none()
        && s.source_failures.is_empty()
        && s.write_errors.is_empty()
        && s.write_failure.is_none();
    let failure = |src: &str| s.source_failures.get(src).cloned();
    let age = |src: &str| s.data_age_s.get(src).copied().flatten();
    let offset = |src: &str| s.gauges.get(&format!("clock.{src}.offset_ms")).copied();
    Health {
        status: if ok { Status::Ok } else { Status::Degraded },
        uptime_s: s.uptime_s,
        recording: s.recording.clone(),
        refusing_sessions: s.refusal.clone().or_else(|| s.write_failure.clone()),
        write_errors: s.write_errors.clone(),
        write_failure: s.write_failure.clone(),
        stages: s.stages.clone(),
        failed_stages,
        sources: Sources {
            board: BoardHealth {
                connected: s.gauges.get("source.board.connected").copied() == Some(1.0),
                failed: failure("board"),
                last_data_age_s: age("board"),
            },
            mocap: MocapHealth {
                configured: mocap,
                failed: failure("mocap"),
                last_data_age_s: age("mocap"),
                announcements: s.counters.get("source.mocap.announced").copied().unwrap_or(0.0),
            },
        },
        stale_sources,
        failed_sources: s.source_failures.keys().cloned().collect(),
        sync_offset_ms: SyncOffsets { board: offset("board"), mocap: offset("mocap") },
        disk: Disk {
            free_bytes: s.gauges.get("service.disk.free_bytes").copied(),
            reserve_bytes: s.gauges.get("service.disk.reserve_bytes").copied(),
        },
        archive: s.archive.clone(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_failed_stage_or_source_is_degraded_and_named() {
        let h = serde_json::to_value(health(&crate::report::tests::degraded(), false)).unwrap();
        assert_eq!(h["status"], "degraded");
        assert_eq!(h["failed_stages"][0], "labeler");
        assert_eq!(h["failed_sources"][0], "board");
        assert_eq!(h["sources"]["board"]["failed"], "opening the serial port /dev/x: not \"there\"");
        assert_eq!(h["sync_offset_ms"]["board"], -0.5);
        assert!(h["sources"]["mocap"]["last_data_age_s"].is_null());
        let mut fine = crate::report::tests::degraded();
        fine.stages.clear();
        fine.source_failures.clear();
        assert_eq!(health(&fine, false).status, Status::Ok);
        // A configured mocap that never sent is stale.
        let h = health(&fine, true);
        assert_eq!((h.status, h.stale_sources), (Status::Degraded, vec!["mocap".to_string()]));
    }
}
