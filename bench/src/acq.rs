//! `stretchcap bench acquisition`: the highest sustained rate the acquisition graph
//! records with zero loss, measured by replaying a simulated take at full speed (the graph
//! blocks on full queues rather than dropping, and every raw row is checked to arrive):
//! one board of a scenario's sheet, or (`--rig large`) four 144-cell boards and 200
//! markers at 360 Hz (`acq_rig`).

use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;
use stretchcap_actors::Pace;
use stretchcap_actors::{Spawner, SystemClock};
use stretchcap_emulators::record::record_world;
use stretchcap_emulators::world::WorldSpec;
use stretchcap_schemas::streams::{BoardReading, CellFrame, RawDatagram, RawSerialChunk};
use stretchcap_schemas::{StreamRecord, board_stream};
use stretchcap_sessions::{Anchors, FlushPolicy, Session};
use stretchcap_stages::graph::{AcquisitionGraph, GraphSpec};
use stretchcap_stages::replay_source::{read_raw, replay_rig};
use stretchcap_workflows::Context;

use crate::Table;
use crate::acq_rig;

/// Which rig `bench acquisition` replays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Rig {
    /// One board: the scenario's sheet, with its mocap.
    #[default]
    One,
    /// Four 144-cell boards (biceps sheets) and 200 markers at 360 Hz.
    Large,
}

/// `bench acquisition`'s figures.
#[derive(Debug, Clone, Serialize)]
pub struct AcquisitionFigures {
    /// The rig.
    pub rig: Rig,
    /// The scenario (of every board's sheet).
    pub scenario: String,
    /// Boards of the rig.
    pub boards: usize,
    /// The mocap's frame rate in the take, Hz.
    pub mocap_hz: f64,
    /// The most markers in one of the take's mocap frames.
    pub markers_per_frame: usize,
    /// Simulated seconds of the take.
    pub seconds: f64,
    /// The take's board rounds.
    pub take_rounds: u64,
    /// The take's mocap frames.
    pub take_mocap_frames: u64,
    /// Wall time of the replay through the graph, s.
    pub wall_s: f64,
    /// Of the wall time, until the replay's last message was taken in, s.
    pub feed_s: f64,
    /// Of the wall time, the shutdown after it: draining every stage and closing every
    /// stream (the write-ahead logs compacted into Parquet segments), s.
    pub drain_s: f64,
    /// Every repeat's wall time, s, in the order they ran.
    pub wall_s_runs: Vec<f64>,
    /// Mocap frames recorded per second.
    pub mocap_frames_per_s: f64,
    /// Board rounds recorded per second.
    pub board_rounds_per_s: f64,
    /// Board readings recorded per second.
    pub readings_per_s: f64,
    /// The mocap rate over the paper's (100 Hz, [`crate::PAPER_MOCAP_HZ`]).
    pub x_mocap_100_hz: f64,
    /// The round rate over the paper's 8 Hz.
    pub x_board_8_hz: f64,
    /// The lesser of the two: how many times the paper's rates the graph sustained.
    pub x_paper: f64,
    /// Simulated seconds over wall seconds: how many times the take's own rates (every
    /// board's and the mocap's) the graph sustained.
    pub x_real_time: f64,
    /// Raw serial chunks, raw datagrams and mocap frames that did not reach the session.
    pub lost: u64,
}

/// The scenario of `bench acquisition`'s one board unless one is named.
pub const DEFAULT_SCENARIO: &str = "elbow";

/// Runs the benchmark on `seconds` of the `rig`'s take (of `scenario` for one board, by
/// default [`DEFAULT_SCENARIO`]; the large rig's sheets are its own, and naming one is
/// refused), replayed `repeats` times (at least once) into a fresh session each; the
/// figures are the repeat of median wall time's, with every repeat's wall time beside them.
pub fn run(
    rig: Rig,
    scenario: Option<&str>,
    seconds: f64,
    repeats: usize,
) -> stretchcap_workflows::Result<AcquisitionFigures> {
    let dir = tempfile::tempdir()?;
    let (take, scenario) = match (rig, scenario) {
        (Rig::One, s) => {
            let s = s.unwrap_or(DEFAULT_SCENARIO);
            (one_board(s, seconds, dir.path())?, s.to_string())
        }
        (Rig::Large, None) => (acq_rig::large_rig(seconds)?, acq_rig::SCENARIO.to_string()),
        (Rig::Large, Some(s)) => {
            return Err(stretchcap_workflows::Error::msg(format!(
                "--scenario {s}: the large rig's four boards read the {} sheet; a scenario applies to --rig one",
                acq_rig::SCENARIO
            )));
        }
    };
    let (boards, take_rounds, take_frames) = (take.serial.len(), take.rounds, take.frames);
    let markers_per_frame = most_markers(&take.datagrams, take.spec.natnet);
    let mocap_hz = if seconds > 0.0 { take_frames as f64 / seconds } else { 0.0 };
    let (spec, serial, datagrams) = (take.spec, take.serial, take.datagrams);
    let replay = |i: usize, serial, datagrams| -> stretchcap_workflows::Result<Run> {
        let out = dir.path().join(format!("out-{i}"));
        let run = replay_once(serial, datagrams, spec.clone(), &out)?;
        // A repeat's session is not needed once counted; the next should not find a full page cache.
        std::fs::remove_dir_all(&out)?;
        Ok(run)
    };
    // Every repeat but the last replays a copy; the last takes the rows themselves, so one
    // replay holds the take in memory once (the peak resident memory beside the figures).
    let last = repeats.max(1) - 1;
    let mut runs = Vec::new();
    for i in 0..last {
        runs.push(replay(i, serial.clone(), datagrams.clone())?);
    }
    runs.push(replay(last, serial, datagrams)?);
    let lost = runs.iter().map(|r| r.lost).max().unwrap_or(0);
    let wall_s_runs: Vec<f64> = runs.iter().map(|r| r.wall_s).collect();
    runs.sort_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
    let r = &runs[runs.len() / 2];
    let (x_mocap, x_board) = (r.frames / r.wall_s / crate::PAPER_MOCAP_HZ, r.rounds / r.wall_s / 8.0);
    Ok(AcquisitionFigures {
        rig,
        scenario,
        boards,
        mocap_hz,
        markers_per_frame,
        seconds,
        take_rounds,
        take_mocap_frames: take_frames,
        wall_s: r.wall_s,
        feed_s: r.feed_s,
        drain_s: r.wall_s - r.feed_s,
        wall_s_runs,
        mocap_frames_per_s: r.frames / r.wall_s,
        board_rounds_per_s: r.rounds / r.wall_s,
        readings_per_s: r.readings / r.wall_s,
        x_mocap_100_hz: x_mocap,
        x_board_8_hz: x_board,
        x_paper: x_mocap.min(x_board),
        x_real_time: seconds / r.wall_s,
        lost,
    })
}

/// One board's take of `scenario` (its sheet and board as `simulate` builds them, seed 1),
/// simulated into a session under `dir` and read back.
fn one_board(scenario: &str, seconds: f64, dir: &std::path::Path) -> stretchcap_workflows::Result<acq_rig::RigTake> {
    let mut spec = WorldSpec::shipped(scenario);
    spec.duration = Some(seconds);
    let built = spec.build()?;
    let source = Session::create(
        &dir.join("sim"),
        serde_json::json!({}),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        FlushPolicy { rows: 65_536, interval_ms: 5_000, segment_rows: 1_000_000, ..FlushPolicy::default() },
    )?;
    let summary = record_world(built.world(), &source, "127.0.0.1:1511", |_| {})?;
    source.close(serde_json::json!({}))?;
    let (serial, datagrams) = read_raw(source.dir())?;
    let (sensor, params) = (&built.scenario.spec.sensor, &built.params);
    let spec =
        GraphSpec::replay(&built.layout, params.board.ne555, sensor.epsilon_r, sensor.dielectric_mm, params.natnet);
    Ok(acq_rig::RigTake { serial: vec![serial], datagrams, rounds: summary.rounds, frames: summary.mocap_frames, spec })
}

/// The most labeled markers in one of `datagrams`' frames.
fn most_markers(datagrams: &[RawDatagram], version: stretchcap_protocol::natnet::NatNetVersion) -> usize {
    datagrams
        .iter()
        .filter_map(|d| match stretchcap_protocol::natnet::decode_packet(&d.bytes, version) {
            Ok(stretchcap_protocol::natnet::Packet::Frame(f)) => Some(f.labeled_markers.len()),
            _ => None,
        })
        .max()
        .unwrap_or(0)
}

/// One replay's times and what it recorded.
struct Run {
    wall_s: f64,
    feed_s: f64,
    frames: f64,
    rounds: f64,
    readings: f64,
    lost: u64,
}

/// Replays the raw rows (per board) through a fresh graph at full speed into a new
/// session at `out`.
fn replay_once(
    serial: Vec<Vec<RawSerialChunk>>,
    datagrams: Vec<RawDatagram>,
    spec: GraphSpec,
    out: &std::path::Path,
) -> stretchcap_workflows::Result<Run> {
    let chunks: Vec<u64> = serial.iter().map(|b| b.len() as u64).collect();
    let packets = datagrams.len() as u64;
    let config = Arc::new(stretchcap_settings::SessionConfig::new("bench", out));
    let recorded = Session::create(
        out,
        serde_json::json!({}),
        Anchors { wall_origin_ns: 0, monotonic_start_ns: 0 },
        stretchcap_actors::flush_policy(config.flush),
    )?;
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let t0 = Instant::now();
    let stats = rt.block_on(async {
        let graph = AcquisitionGraph::spawn(Spawner::new(config, SystemClock::shared()), &recorded, spec).await;
        let stats =
            replay_rig(serial, datagrams, graph.serial_batch_inputs(), graph.datagram_batch_input(), Pace::Max).await;
        let fed = t0.elapsed().as_secs_f64();
        let status = graph.shutdown().await;
        (stats, status, fed)
    });
    let wall = t0.elapsed().as_secs_f64();
    recorded.close(stats.1).context("closing")?;
    let inspect = stretchcap_sessions::inspect(recorded.dir())?;
    let rows = |n: &str| inspect.streams.iter().find(|s| s.name == n).map_or(0, |s| s.rows);
    let boards = 0..chunks.len();
    let summed = |kind: &str| boards.clone().map(|b| rows(&board_stream(kind, b))).sum::<u64>();
    // The graph blocks on full queues instead of dropping, so nothing should be lost; what
    // is, is counted (and the rates then overstate what was sustained).
    let lost = chunks
        .iter()
        .enumerate()
        .map(|(b, &n)| n.saturating_sub(rows(&board_stream(RawSerialChunk::STREAM, b))))
        .sum::<u64>()
        + packets.saturating_sub(rows("raw_natnet"))
        + packets.saturating_sub(rows("mocap_frames"));
    Ok(Run {
        wall_s: wall,
        feed_s: stats.2,
        frames: rows("mocap_frames") as f64,
        rounds: summed(CellFrame::STREAM) as f64,
        readings: summed(BoardReading::STREAM) as f64,
        lost,
    })
}

impl Table for AcquisitionFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(
            out,
            "| take | wall s (feed + drain) | mocap frames/s | × 100 Hz | board rounds/s | × 8 Hz | readings/s | × real time | lost |"
        );
        row!(out, "|---|---|---|---|---|---|---|---|---|");
        let boards = if self.boards == 1 { String::new() } else { format!("{} boards, ", self.boards) };
        row!(
            out,
            "| {} {:.0} s ({boards}{} rounds, {} frames of up to {} markers at {:.0} Hz) | {:.2} ({:.2} + {:.2}) | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.1} | {} |",
            self.scenario,
            self.seconds,
            self.take_rounds,
            self.take_mocap_frames,
            self.markers_per_frame,
            self.mocap_hz,
            self.wall_s,
            self.feed_s,
            self.drain_s,
            self.mocap_frames_per_s,
            self.x_mocap_100_hz,
            self.board_rounds_per_s,
            self.x_board_8_hz,
            self.readings_per_s,
            self.x_real_time,
            self.lost
        );
        if self.wall_s_runs.len() > 1 {
            let walls: Vec<String> = self.wall_s_runs.iter().map(|w| format!("{w:.2}")).collect();
            row!(out, "\n{} replays, wall s in turn: {}; the table is the median's.", walls.len(), walls.join(", "));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scenario_for_the_large_rig_is_refused_naming_it() {
        let err = match run(Rig::Large, Some("wrist"), 1.0, 1) {
            Err(e) => e.to_string(),
            Ok(f) => panic!("ran {f:?}"),
        };
        assert!(err.contains("--scenario wrist") && err.contains("--rig one"), "{err}");
    }
}
