//! `stretchcap serve` end to end: the service starts the board and mocap emulators itself
//! (pty and UDP loopback), three sessions are started and stopped through `stretchcap ctl`,
//! and each is checked against the simulator's truth; SIGTERM closes the service cleanly.
//! And: off loopback, a request without the bearer token is refused.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use stretchcap_schemas::streams::{CellFrame, MocapFrame, SyncedFrame, TruthClock, TruthMocapFrame, TruthRound};
use stretchcap_sessions::{Manifest, SessionState, StreamReader};

const EXE: &str = env!("CARGO_BIN_EXE_stretchcap");

/// The tests checked against the simulator's truth in real time, and schemathesis (which
/// takes a core for its seconds), take turns: on a 2-core machine the truth test's first
/// session, which fits both clocks from scratch, came out 5.2 mm off beside schemathesis
/// (the same failure `record.rs` guards against the same way).
static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Kills the service if the test fails before it is stopped.
struct Service(Child);

impl Drop for Service {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `serve` and returns it with the URL it printed.
fn serve(config: &Path, listen: &str, token: Option<&str>) -> (Service, String) {
    let mut cmd = Command::new(EXE);
    cmd.args(["serve", "--config", config.to_str().unwrap(), "--listen", listen]);
    cmd.env_remove("STRETCHCAP_TOKEN");
    if let Some(t) = token {
        cmd.env("STRETCHCAP_TOKEN", t);
    }
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    assert!(line.starts_with("http://"), "serve printed {line:?}");
    (Service(child), line.trim().to_string())
}

fn ctl(url: &str, args: &[&str]) -> String {
    let o =
        Command::new(EXE).args(["ctl", "--server", url]).args(args).env_remove("STRETCHCAP_TOKEN").output().unwrap();
    assert!(o.status.success(), "ctl {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

fn lab_config(dir: &Path, command: u16, data: u16) -> std::path::PathBuf {
    let layout = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let config = dir.join("lab.toml");
    std::fs::write(
        &config,
        format!(
            "[session]\nname = \"lab\"\noutput_dir = \"sessions\"\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {:?}\nbaud = 921600\n\n[sources.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\ncommand_port = {command}\ndata_port = 0\n\n[emulators]\nscenario = \"wrist\"\nseed = 5\nrun_s = 40\nmocap_data_port = {data}\n",
            layout.display().to_string(),
            dir.join("board-tty").display().to_string(),
        ),
    )
    .unwrap();
    config
}

fn wait_until(what: &str, timeout: Duration, mut ok: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ok() {
        assert!(start.elapsed() < timeout, "{what}: not within {timeout:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Waits until `ctl status` says both sources are sending: `ok`, exit 0.
fn wait_for_sources(url: &str) {
    wait_until("both sources sending", Duration::from_secs(20), || {
        let o = Command::new(EXE).args(["ctl", "--server", url, "status", "--json"]).output().unwrap();
        let h: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(o.status.success(), h["status"] == "ok", "ctl status exit {:?} for {}", o.status, h["status"]);
        o.status.success()
    });
}

#[test]
fn serve_records_three_sessions_through_its_api_against_the_truth() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let config = lab_config(dir.path(), free_port(), free_port());
    let (mut service, url) = serve(&config, "127.0.0.1:0", None);
    wait_for_sources(&url);
    let mut ids = Vec::new();
    for (i, subject) in ["P1", "P2", "P3"].iter().enumerate() {
        let id = ctl(&url, &["start", "--subject", subject, "--notes", &format!("take {i}")]).trim().to_string();
        std::thread::sleep(Duration::from_secs(3));
        let stopped = ctl(&url, &["stop", &id]);
        assert!(stopped.contains(&id) && stopped.contains("closed"), "{stopped}");
        ids.push(id);
        std::thread::sleep(Duration::from_millis(700));
    }
    let list: serde_json::Value = serde_json::from_str(&ctl(&url, &["list", "--json"])).unwrap();
    let list = list.as_array().unwrap();
    assert_eq!(list.iter().map(|s| s["id"].as_str().unwrap()).collect::<Vec<_>>(), ids);
    assert!(list.iter().all(|s| s["state"] == "closed"), "{list:?}");
    assert_eq!(list[1]["annotations"]["subject"], "P2");
    // An annotation after the take; `--json` prints the session the API returns.
    let annotated: serde_json::Value =
        serde_json::from_str(&ctl(&url, &["annotate", &ids[0], "--notes", "re-noted", "--json"])).unwrap();
    assert_eq!(annotated["id"], ids[0].as_str());
    assert_eq!(
        (&annotated["annotations"]["notes"], &annotated["annotations"]["subject"]),
        (&"re-noted".into(), &"P1".into())
    );
    let metrics = ctl(&url, &["status"]);
    assert!(metrics.contains("status     ok"), "{metrics}");

    // SIGTERM: the service ends cleanly, every session closed (none needs recovery).
    let pid = service.0.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let status = service.0.wait().unwrap();
    assert!(status.success(), "serve ended with {status}");

    // The truth: the emulators' world, simulated, placed on the service's timeline by the
    // wall-clock instants the emulators noted when they started (`sim --take`).
    let sessions = dir.path().join("sessions");
    let truth = dir.path().join("truth");
    let s = Command::new(EXE)
        .args(["simulate", "--scenario", "wrist", "--seed", "5", "--duration", "40", "--no-c3d"])
        .args(["--out", truth.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let rounds = StreamReader::<TruthRound>::open(&truth).unwrap().read_all().unwrap();
    let true_mocap = StreamReader::<TruthMocapFrame>::open(&truth).unwrap().read_all().unwrap();
    let true_clocks = StreamReader::<TruthClock>::open(&truth).unwrap().read_all().unwrap();
    let board_truth = true_clocks.iter().find(|c| c.source == "board").unwrap();
    let board_us = |host_ns: u64| board_truth.offset_us + host_ns as f64 * 1e-3 * (1.0 + board_truth.drift_ppm * 1e-6);
    let take = |kind: &str| -> serde_json::Value {
        let path = sessions.join("emulators").join(format!("{kind}-take-1.json"));
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    };
    assert!(!sessions.join("emulators/board-take-2.json").exists(), "the board emulator was restarted");
    let mocap_take = take("mocap");
    let mut last_frame = 0;
    let mut samples = Vec::new();
    for id in &ids {
        let out = sessions.join(id);
        let manifest = Manifest::read(&out).unwrap();
        assert_eq!(manifest.state, SessionState::Closed, "{id}");
        let cells = StreamReader::<CellFrame>::open(&out).unwrap().read_all().unwrap();
        let frames = StreamReader::<MocapFrame>::open(&out).unwrap().read_all().unwrap();
        let synced = StreamReader::<SyncedFrame>::open(&out).unwrap().read_all().unwrap();
        // About 3 s at ~8 Hz and 100 Hz.
        let complete = cells.iter().filter(|c| c.complete).count();
        assert!(complete >= 18, "{id}: {complete} complete cell frames");
        assert!(frames.len() >= 250, "{id}: {} mocap frames", frames.len());
        // Sessions follow each other on one warm connection: frame numbers only go up,
        // and within a session none is missing.
        let numbers: Vec<u64> = frames.iter().map(|f| f.frame.0).collect();
        assert!(numbers[0] > last_frame, "{id}: frames start at {} after {last_frame}", numbers[0]);
        assert!(numbers.windows(2).all(|w| w[1] == w[0] + 1), "{id}: a mocap frame is missing");
        last_frame = *numbers.last().unwrap();
        let (matched, worst) = common::matched_rounds(&cells, &rounds, board_us);
        eprintln!("{id}: {matched} of {complete} complete rounds matched the truth, worst cell {worst:.3} pF");
        assert!(matched * 10 >= complete * 9, "{id}: {matched} of {complete} rounds matched");
        assert!(worst < 1.0, "{id}: worst cell error {worst} pF");
        let shift = manifest.anchors.wall_origin_ns - mocap_take["wall_ns_at_take_start"].as_i64().unwrap()
            + mocap_take["take_start_ns"].as_i64().unwrap();
        let (mean, n) = common::synced_marker_error(&synced, &true_mocap, |h| (h as i64 + shift) as f64);
        eprintln!("{id}: synchronized markers {mean:.3} mm from the truth over {n} samples");
        assert!(mean < 0.5, "{id}: synchronized markers {mean} mm from the truth");
        samples.push(n);
    }
    // The first session fits both clocks from scratch (3 windows of 1 s) before its rounds
    // are synchronized; the next ones start from the fits the previous one left.
    assert!(samples[0] >= 10, "first session: {samples:?} synchronized marker samples");
    assert!(samples[1..].iter().all(|&n| n > 150), "later sessions: {samples:?} synchronized marker samples");
}

#[test]
fn off_loopback_the_api_needs_the_token() {
    let dir = tempfile::tempdir().unwrap();
    let config = lab_config(dir.path(), free_port(), free_port());
    // No token: the service refuses to listen beyond this machine.
    let o = Command::new(EXE)
        .args(["serve", "--config", config.to_str().unwrap(), "--listen", "0.0.0.0:0"])
        .env_remove("STRETCHCAP_TOKEN")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("needs a bearer token") && err.contains("STRETCHCAP_TOKEN"), "{err}");

    let token = "s3cret-token-for-the-test";
    let (_service, url) = serve(&config, "0.0.0.0:0", Some(token));
    let url = url.replace("0.0.0.0", "127.0.0.1");
    for args in [vec!["list"], vec!["status"], vec!["start"]] {
        let o = Command::new(EXE)
            .args(["ctl", "--server", &url])
            .args(&args)
            .env_remove("STRETCHCAP_TOKEN")
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?} without a token succeeded");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("401") && err.contains("bearer token"), "{err}");
        let o = Command::new(EXE)
            .args(["ctl", "--server", &url, "--token", "s3cret-token-for-the-tesT"])
            .args(&args)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?} with a wrong token succeeded");
    }
    let o = Command::new(EXE).args(["ctl", "--server", &url, "--token", token, "list"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).trim().is_empty(), "no sessions yet");
}

fn get(url: &str) -> String {
    let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
    agent.get(url).call().unwrap().body_mut().read_to_string().unwrap()
}

/// A source that cannot start is failed in `/health` (degraded, with the reason) and in
/// `/metrics`, and tried again: once its data port is free the mocap source starts.
#[test]
fn serve_marks_a_source_that_cannot_start_failed_and_retries_it() {
    let dir = tempfile::tempdir().unwrap();
    let holder = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let taken = holder.local_addr().unwrap().port();
    let layout = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let missing = dir.path().join("no-such-tty");
    let config = dir.path().join("lab.toml");
    std::fs::write(
        &config,
        format!(
            "[session]\nname = \"lab\"\noutput_dir = \"sessions\"\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {:?}\nbaud = 921600\n\n[sources.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\ncommand_port = {}\ndata_port = {taken}\n",
            layout.display().to_string(),
            missing.display().to_string(),
            free_port(),
        ),
    )
    .unwrap();
    let (_service, url) = serve(&config, "127.0.0.1:0", None);
    let health = || serde_json::from_str::<serde_json::Value>(&get(&format!("{url}/health"))).unwrap();
    wait_until("both sources failed", Duration::from_secs(10), || {
        health()["failed_sources"].as_array().unwrap().len() == 2
    });
    let h = health();
    assert_eq!(h["status"], "degraded");
    // Degraded in the status code too, and `ctl status` exits 6 after printing it.
    let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
    assert_eq!(agent.get(format!("{url}/health")).call().unwrap().status(), 503);
    let o = Command::new(EXE).args(["ctl", "--server", &url, "status"]).output().unwrap();
    assert_eq!(o.status.code(), Some(6), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("status     degraded"));
    let board = h["sources"]["board"]["failed"].as_str().unwrap();
    assert!(board.contains(missing.to_str().unwrap()), "{h}");
    let mocap = h["sources"]["mocap"]["failed"].as_str().unwrap();
    assert!(mocap.contains(&format!("127.0.0.1:{taken}")) && mocap.contains("in use"), "{h}");
    let metrics = get(&format!("{url}/metrics"));
    assert!(
        metrics.contains("stretchcap_source_failed{source=\"mocap\",reason=\"binding the NatNet data socket"),
        "{metrics}"
    );
    assert!(metrics.contains("stretchcap_source_failed{source=\"board\""), "{metrics}");
    // Tried again: with the port free, the mocap source starts (retries back off 1, 2, 4 s).
    drop(holder);
    wait_until("the mocap source started", Duration::from_secs(15), || {
        health()["failed_sources"].as_array().unwrap().iter().all(|s| s != "mocap")
    });
    assert!(health()["sources"]["mocap"]["failed"].is_null());
    let metrics = get(&format!("{url}/metrics"));
    assert!(!metrics.contains("stretchcap_source_failed{source=\"mocap\""), "{metrics}");
    assert!(metrics.contains("stretchcap_events_total{meter=\"source.mocap.failures\"}"), "{metrics}");
}

/// The rows `/metrics` reports durable, by stream (`recorder.STREAM.durable_rows`).
fn durable_rows(metrics: &str) -> std::collections::BTreeMap<String, u64> {
    metrics
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("stretchcap_gauge{meter=\"recorder.")?;
            let (stream, value) = rest.split_once(".durable_rows\"} ")?;
            Some((stream.to_string(), value.trim().parse::<f64>().ok()? as u64))
        })
        .collect()
}

/// SIGKILL mid-session: the restarted service recovers the session it left open, lists it
/// `recovered`, and every row `/metrics` reported durable before the kill is in it; the
/// mocap stream ends at most about one flush interval (100 ms) before the kill.
#[test]
fn a_killed_serve_recovers_its_session_on_restart_with_every_durable_row() {
    let dir = tempfile::tempdir().unwrap();
    let config = lab_config(dir.path(), free_port(), free_port());
    let (mut service, url) = serve(&config, "127.0.0.1:0", None);
    wait_for_sources(&url);
    let id = ctl(&url, &["start", "--subject", "K"]).trim().to_string();
    std::thread::sleep(Duration::from_secs(4));
    let durable = durable_rows(&get(&format!("{url}/metrics")));
    assert!(durable.get("mocap_frames").is_some_and(|&n| n > 200), "{durable:?}");
    assert!(Command::new("kill").args(["-KILL", &service.0.id().to_string()]).status().unwrap().success());
    let killed_wall_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as i64;
    service.0.wait().unwrap();
    let out = dir.path().join("sessions").join(&id);
    assert_eq!(Manifest::read(&out).unwrap().state, SessionState::Open, "the kill left the session open");

    let (_service, url) = serve(&config, "127.0.0.1:0", None);
    let list: serde_json::Value = serde_json::from_str(&ctl(&url, &["list", "--json"])).unwrap();
    let session = list.as_array().unwrap().iter().find(|s| s["id"] == id.as_str()).unwrap().clone();
    assert_eq!(session["state"], "recovered", "{session}");
    assert!(session["stopped_because"].as_str().unwrap().contains("killed"), "{session}");
    for (stream, n) in &durable {
        let kept = session["rows"][stream].as_u64().unwrap_or(0);
        eprintln!("{stream}: {n} rows reported durable before the kill, {kept} recovered");
        assert!(kept >= *n, "{stream}: {n} rows were reported durable, {kept} recovered");
    }
    let manifest = Manifest::read(&out).unwrap();
    assert_eq!(manifest.state, SessionState::Closed);
    let frames = StreamReader::<MocapFrame>::open(&out).unwrap().read_all().unwrap();
    let numbers: Vec<u64> = frames.iter().map(|f| f.frame.0).collect();
    assert!(numbers.windows(2).all(|w| w[1] == w[0] + 1), "a recovered mocap frame is missing");
    let last_wall_ns = manifest.anchors.wall_origin_ns + frames.last().unwrap().host_time_ns.0 as i64;
    let lost_ms = (killed_wall_ns - last_wall_ns) as f64 * 1e-6;
    eprintln!("the recovered mocap stream ends {lost_ms:.0} ms before the kill");
    // One flush interval (100 ms), plus what was still on its way through the graph.
    assert!(lost_ms < 400.0, "{lost_ms} ms of mocap frames lost");
}

/// A tmpfs mounted for one test, unmounted when dropped.
struct SmallDisk(std::path::PathBuf);

impl SmallDisk {
    /// Mounts a tmpfs of `mb` MB at `at`; `None` (with the reason) where mounting is not
    /// allowed here.
    fn mount(at: &Path, mb: u32) -> Option<SmallDisk> {
        std::fs::create_dir_all(at).unwrap();
        let o = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={mb}m"), "tmpfs", at.to_str().unwrap()])
            .output()
            .ok()?;
        if !o.status.success() {
            eprintln!(
                "SKIPPED: this machine does not let the test mount a tmpfs: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            return None;
        }
        Some(SmallDisk(at.to_path_buf()))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// Writes 1 MB blocks into `path` until the disk refuses one.
fn fill(path: &Path) -> u64 {
    use std::io::Write;
    let mut f = std::fs::File::create(path).unwrap();
    let block = vec![7u8; 1 << 20];
    let mut written = 0;
    while f.write_all(&block).is_ok() {
        written += block.len() as u64;
    }
    let _ = f.sync_all();
    written
}

/// A real full disk: a tmpfs of the test's own is filled during a session. `/health` says
/// degraded within 2 s, each writer keeps at most `max_pending_rows` in memory (the rest
/// counted lost), the session is closed with the reason (its ballast makes the room), every
/// row reported durable before the disk filled is in it, and once the disk has room again
/// the service takes sessions again.
#[test]
fn a_disk_that_fills_during_a_session_closes_it_with_every_accepted_row() {
    let dir = tempfile::tempdir().unwrap();
    let Some(disk) = SmallDisk::mount(&dir.path().join("disk"), 64) else { return };
    let config = lab_config(dir.path(), free_port(), free_port());
    let mut text = std::fs::read_to_string(&config).unwrap().replace(
        "output_dir = \"sessions\"",
        &format!("output_dir = {:?}", disk.0.join("sessions").display().to_string()),
    );
    text.push_str("\n[flush]\nrows = 20\ninterval_ms = 100\nmax_pending_rows = 20\n\n[serve]\ndisk_reserve_mb = 0\ndisk_ballast_mb = 8\n");
    std::fs::write(&config, text).unwrap();
    let (_service, url) = serve(&config, "127.0.0.1:0", None);
    let health = || serde_json::from_str::<serde_json::Value>(&get(&format!("{url}/health"))).unwrap();
    wait_for_sources(&url);
    let id = ctl(&url, &["start"]).trim().to_string();
    std::thread::sleep(Duration::from_secs(2));
    let durable = durable_rows(&get(&format!("{url}/metrics")));
    assert!(durable.get("mocap_frames").is_some_and(|&n| n > 100), "{durable:?}");

    let filled_at = Instant::now();
    let filler = disk.0.join("filler");
    let written = fill(&filler);
    eprintln!("filled the disk with {} MB", written >> 20);
    let mut peak_pending = 0.0f64;
    let mut degraded_after = None;
    let stopped_because = loop {
        assert!(filled_at.elapsed() < Duration::from_secs(20), "the session was not closed after the disk filled");
        let metrics = get(&format!("{url}/metrics"));
        for l in metrics.lines().filter(|l| l.contains(".pending_rows\"}")) {
            peak_pending = peak_pending.max(l.rsplit(' ').next().unwrap().parse().unwrap());
        }
        let h = health();
        if degraded_after.is_none() && h["status"] == "degraded" {
            degraded_after = Some(filled_at.elapsed());
            eprintln!("health: {}", h);
        }
        let list: serde_json::Value = serde_json::from_str(&ctl(&url, &["list", "--json"])).unwrap();
        let s = list.as_array().unwrap().iter().find(|s| s["id"] == id.as_str()).unwrap().clone();
        if s["state"] == "closed" {
            break s["stopped_because"].as_str().unwrap().to_string();
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let degraded_after = degraded_after.expect("health never said degraded");
    eprintln!("degraded {degraded_after:?} after the disk filled; closed because: {stopped_because}");
    assert!(degraded_after <= Duration::from_secs(2), "degraded only after {degraded_after:?}");
    assert!(
        stopped_because.contains("writing session") && stopped_because.contains("No space left"),
        "{stopped_because}"
    );
    assert!(peak_pending <= 20.0, "a writer held {peak_pending} rows (bound 20)");
    let metrics = get(&format!("{url}/metrics"));
    let lost: f64 = metrics
        .lines()
        .find_map(|l| l.strip_prefix("stretchcap_events_total{meter=\"recorder.mocap_frames.lost_rows\"} "))
        .map_or(0.0, |v| v.trim().parse().unwrap());
    eprintln!("mocap rows lost to the full buffer: {lost}");
    assert!(lost > 0.0, "rows beyond the buffer were not counted lost");
    // New sessions are refused while the disk takes no writes.
    let o = Command::new(EXE).args(["ctl", "--server", &url, "start"]).env_remove("STRETCHCAP_TOKEN").output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("507"), "started on a full disk");

    std::fs::remove_file(&filler).unwrap();
    let out = disk.0.join("sessions").join(&id);
    let manifest = Manifest::read(&out).unwrap();
    assert_eq!(manifest.state, SessionState::Closed);
    let summary = stretchcap_sessions::peek(&out).unwrap();
    for (stream, n) in &durable {
        let s = summary.streams.iter().find(|s| &s.name == stream).unwrap();
        eprintln!("{stream}: {n} durable before the disk filled, {} in the closed session", s.rows);
        assert!(s.rows >= *n && s.open_wals == 0, "{stream}: {n} durable before, {s:?} after");
        // Retries went into the same write-ahead log: one log, one segment (a stream
        // that had no row yet, e.g. clock estimates 2 s in, has none).
        assert_eq!(s.segments, u64::from(s.rows > 0), "{stream}: {s:?}");
    }
    assert!(!out.join(stretchcap_sessions::BALLAST_FILE).exists());
    wait_until("sessions taken again", Duration::from_secs(10), || health()["write_failure"].is_null());
    let id2 = ctl(&url, &["start"]).trim().to_string();
    assert_ne!(id2, id);
}

/// 200 slow clients (each sent half a request's headers and stopped) do not hold the API up:
/// `/health` answers with p99 under 100 ms meanwhile, the connections show in `/metrics`,
/// and each slow one is closed at `[serve] http_header_timeout_ms`.
#[test]
fn slow_clients_neither_block_health_nor_stay_connected() {
    use std::io::{Read, Write};
    let dir = tempfile::tempdir().unwrap();
    let layout = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let config = dir.path().join("lab.toml");
    std::fs::write(
        &config,
        format!(
            "[session]\nname = \"lab\"\noutput_dir = \"sessions\"\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {:?}\nbaud = 921600\n\n[serve]\nhttp_header_timeout_ms = 3000\n",
            layout.display().to_string(),
            dir.path().join("no-board").display().to_string(),
        ),
    )
    .unwrap();
    let (_service, url) = serve(&config, "127.0.0.1:0", None);
    let addr = url.trim_start_matches("http://").to_string();
    let opened = Instant::now();
    let mut slow: Vec<std::net::TcpStream> = (0..200)
        .map(|_| {
            let mut s = std::net::TcpStream::connect(&addr).unwrap();
            s.write_all(b"GET /health HTTP/1.1\r\nHost: x\r\nX-Slow: ").unwrap();
            s
        })
        .collect();
    let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
    let mut times = Vec::new();
    while opened.elapsed() < Duration::from_millis(2000) {
        let t = Instant::now();
        let body = agent.get(format!("{url}/health")).call().unwrap().body_mut().read_to_string().unwrap();
        times.push(t.elapsed().as_secs_f64() * 1e3);
        assert!(body.contains("\"status\""), "{body}");
    }
    times.sort_by(f64::total_cmp);
    let p99 = times[(times.len() * 99).div_ceil(100) - 1];
    eprintln!(
        "/health with 200 slow clients: {} requests, median {:.2} ms, p99 {p99:.2} ms",
        times.len(),
        times[times.len() / 2]
    );
    assert!(p99 < 100.0, "/health p99 {p99} ms with 200 slow clients");
    let metrics = get(&format!("{url}/metrics"));
    let open: f64 =
        metrics.lines().find_map(|l| l.strip_prefix("stretchcap_http_connections ")).unwrap().trim().parse().unwrap();
    assert!(open >= 200.0, "{open} connections open");
    // Past the header timeout every slow client has been closed.
    for s in &mut slow {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut buf = [0u8; 512];
        match s.read(&mut buf) {
            Ok(n) => {
                let answer = String::from_utf8_lossy(&buf[..n]);
                assert!(n == 0 || answer.starts_with("HTTP/1.1 408"), "a slow client got {answer:?}");
            }
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => {}
            Err(e) => panic!("a slow client is still connected {:?} after it stopped: {e}", opened.elapsed()),
        }
    }
}

/// Motive's default through the service: the emulator multicasts (`[emulators]
/// mocap_multicast`), SERVERINFO announces the group, and a session records every frame,
/// none missing, all from the group's one sender.
#[test]
fn serve_records_a_multicasting_mocap() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let data = free_port();
    let config = lab_config(dir.path(), free_port(), data);
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str(&format!("mocap_multicast = \"239.255.42.99:{data}\"\n"));
    std::fs::write(&config, text).unwrap();
    let (_service, url) = serve(&config, "127.0.0.1:0", None);
    wait_for_sources(&url);
    // `--json` here: one JSON document each, the API's reply.
    let started: serde_json::Value = serde_json::from_str(&ctl(&url, &["start", "--json"])).unwrap();
    let id = started["id"].as_str().unwrap().to_string();
    assert_eq!(started["state"], "recording");
    std::thread::sleep(Duration::from_secs(3));
    let stopped: serde_json::Value = serde_json::from_str(&ctl(&url, &["stop", &id, "--json"])).unwrap();
    assert_eq!(stopped["state"], "closed", "{stopped}");
    let out = dir.path().join("sessions").join(&id);
    let frames = StreamReader::<MocapFrame>::open(&out).unwrap().read_all().unwrap();
    assert_eq!(stopped["rows"]["mocap_frames"].as_u64(), Some(frames.len() as u64), "{stopped}");
    assert!(frames.len() >= 250, "{} mocap frames in 3 s at 100 Hz", frames.len());
    let numbers: Vec<u64> = frames.iter().map(|f| f.frame.0).collect();
    assert!(numbers.windows(2).all(|w| w[1] == w[0] + 1), "a multicast mocap frame is missing");
    let raw = StreamReader::<stretchcap_schemas::streams::RawDatagram>::open(&out).unwrap().read_all().unwrap();
    let senders: std::collections::BTreeSet<String> = raw.into_iter().map(|d| d.source).collect();
    assert_eq!(senders.len(), 1, "{senders:?}");
    assert!(senders.iter().all(|s| s.ends_with(&format!(":{data}"))), "{senders:?}");
}

/// schemathesis (PyPI) against a real `serve` with a token: requests generated from the
/// OpenAPI document, broken ones, and stateful sequences (start, annotate, stop). No 5xx,
/// every response as documented, authentication enforced. A fixed seed: the same run each
/// time.
#[test]
fn schemathesis_finds_no_failure_in_the_control_api() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let config = lab_config(dir.path(), free_port(), free_port());
    let token = "tok-schemathesis-1234";
    let (_service, url) = serve(&config, "127.0.0.1:0", Some(token));
    let o = Command::new("schemathesis")
        .args(["run", &format!("{url}/openapi.json"), "--checks", "all", "--max-examples", "25", "--seed", "1"])
        .args(["-H", &format!("Authorization: Bearer {token}")])
        .env("NO_COLOR", "1")
        .current_dir(dir.path())
        .output()
        .unwrap_or_else(|e| panic!("schemathesis is needed for this test (scripts/install.sh installs it): {e}"));
    let out = String::from_utf8_lossy(&o.stdout);
    let summary = out.lines().skip_while(|l| !l.contains("SUMMARY")).collect::<Vec<_>>().join("\n");
    eprintln!("{summary}");
    assert!(o.status.success(), "schemathesis found failures:\n{out}\n{}", String::from_utf8_lossy(&o.stderr));
}

/// "Hold still, re-zero" through `serve`: with a model configured and the emulated subject at
/// rest, `ctl rezero` answers with the gains of every cell, near 1 on the sheet and donning
/// the model was trained on; the session records the request and the new gains.
#[test]
fn serve_rezeroes_the_live_reconstruction_on_request_and_records_it() {
    use stretchcap_schemas::streams::{BaselineCorrection, EventKind, PipelineEvent};
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let train = dir.path().join("train");
    let t = train.to_str().unwrap();
    let run = |args: &[&str]| {
        let o = Command::new(EXE).args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    run(&["simulate", "--scenario", "wrist", "--duration", "40", "--no-c3d", "--quiet", "--out", t]);
    run(&["label", t, "--quiet"]);
    let model = dir.path().join("model");
    run(&["train", t, "--model", "linear", "--out", model.to_str().unwrap(), "--quiet"]);
    let config = lab_config(dir.path(), free_port(), free_port());
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str(&format!("still = true\n\n[serve]\nmodel = {:?}\n", model.display().to_string()));
    std::fs::write(&config, text).unwrap();
    let (_service, url) = serve(&config, "127.0.0.1:0", None);
    wait_for_sources(&url);
    let started: serde_json::Value = serde_json::from_str(&ctl(&url, &["start", "--json"])).unwrap();
    let id = started["id"].as_str().unwrap().to_string();
    std::thread::sleep(Duration::from_secs(2));
    let r: serde_json::Value = serde_json::from_str(&ctl(&url, &["rezero", &id, "--json"])).unwrap();
    assert_eq!(r["session"], id.as_str(), "{r}");
    assert!(r["rounds"].as_u64().unwrap() >= 8, "{r}");
    let gains: Vec<f64> = r["gains"].as_array().unwrap().iter().map(|g| g.as_f64().unwrap()).collect();
    assert_eq!(gains.len(), 92);
    // Near one, but only as near as the card's rest reading is to the subject's: it comes
    // from the training rows nearest rest of a moving take (the known answer is below).
    assert!(
        gains.iter().all(|g| (0.8..1.25).contains(g)),
        "gains {:?}",
        (r["gain_min"].clone(), r["gain_max"].clone())
    );
    ctl(&url, &["stop", &id]);
    let out = dir.path().join("sessions").join(&id);
    let rows = StreamReader::<BaselineCorrection>::open(&out).unwrap().read_all().unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0].trigger, "rezero");
    // Each gain is the card's rest reading over the cell's median in the window's rounds,
    // as the session recorded them.
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("model.json")).unwrap()).unwrap();
    let rest: Vec<f64> = card["rest_cells_pf"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let (from, to) = (rows[0].window_start_ns, rows[0].window_end_ns);
    let window: Vec<CellFrame> = StreamReader::<CellFrame>::open(&out)
        .unwrap()
        .read_all()
        .unwrap()
        .into_iter()
        .filter(|c| (from..=to).contains(&c.host_time_ns.0))
        .collect();
    assert_eq!(window.len(), rows[0].rounds as usize, "the window's rounds as recorded");
    for (cell, (&expected, &gain)) in rest.iter().zip(&rows[0].gains).enumerate() {
        let median =
            stretchcap_learn::calibrate::median(&mut window.iter().map(|c| c.cells_pf[cell]).collect::<Vec<_>>());
        assert!(
            (gain - expected / median).abs() < 1e-12 * gain.abs(),
            "cell {cell}: gain {gain}, rest {expected} over {median}"
        );
    }
    // The same gains (JSON's decimal text rounds the last bit).
    assert!(rows[0].gains.iter().zip(&gains).all(|(a, b)| (a - b).abs() < 1e-12), "{:?}", rows[0].gains);
    let events = StreamReader::<PipelineEvent>::open(&out).unwrap().read_all().unwrap();
    let asked: Vec<&str> = events.iter().filter(|e| e.kind == EventKind::Request).map(|e| e.detail.as_str()).collect();
    assert_eq!(asked.len(), 2, "{asked:?}");
    assert!(asked[0].contains("asked by api") && asked[1].contains("done from"), "{asked:?}");

    // A replay re-zeros over the same rounds: the same gains, and the live predictions bit
    // for bit.
    use stretchcap_schemas::streams::ModelPrediction;
    let again = dir.path().join("replay");
    let (o, a, m) = (out.to_str().unwrap(), again.to_str().unwrap(), model.to_str().unwrap());
    run(&["replay", o, "--out", a, "--model", m, "--speed", "max", "--quiet"]);
    let replayed = StreamReader::<BaselineCorrection>::open(&again).unwrap().read_all().unwrap();
    assert_eq!(replayed, rows);
    let live = StreamReader::<ModelPrediction>::open(&out).unwrap().read_all().unwrap();
    let replay = StreamReader::<ModelPrediction>::open(&again).unwrap().read_all().unwrap();
    assert!(live.len() > 20, "{} live predictions", live.len());
    assert_eq!(replay, live);
}
