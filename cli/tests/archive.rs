//! `archive push` and `query` as a lab runs them: two processes pushing at once (one of them
//! a session the other also pushes), a push again writing nothing, `query --json` and the
//! Python `deltalake` reader both giving `inspect --json`'s row counts, refusals by name.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stretchcap"))
}

fn stretchcap(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn ok(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null)
}

/// Rows per stream, as `inspect --json` counts them.
fn inspected(session: &Path) -> BTreeMap<String, u64> {
    let s = ok(&stretchcap(&["inspect", session.to_str().unwrap(), "--json"]));
    s["streams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| (t["name"].as_str().unwrap().into(), t["rows"].as_u64().unwrap()))
        .collect()
}

fn simulate(dir: &Path, seed: &str) {
    ok(&stretchcap(&[
        "simulate",
        "--scenario",
        "wrist",
        "--duration",
        "6",
        "--seed",
        seed,
        "--no-c3d",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
    ]));
}

#[test]
fn sessions_pushed_at_once_land_once_and_every_reader_counts_inspects_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("take-a"), tmp.path().join("take-b"));
    simulate(&a, "1");
    simulate(&b, "2");
    // take-b as a rig's session: a second board's cells beside the first's, as
    // `cell_frames.board1` (here the first board's again).
    let streams = b.join("streams");
    std::fs::create_dir_all(streams.join("cell_frames.board1")).unwrap();
    for f in std::fs::read_dir(streams.join("cell_frames")).unwrap() {
        let f = f.unwrap();
        std::fs::copy(f.path(), streams.join("cell_frames.board1").join(f.file_name())).unwrap();
    }
    let archive = tmp.path().join("archive");
    let to = archive.to_str().unwrap();

    // Two processes at once; both push take-a.
    let spawn = |sessions: &[&Path]| {
        let mut c = bin();
        c.args(["archive", "push", "--to", to, "--rig", "bench-rig", "--json"]);
        c.args(sessions.iter().map(|s| s.to_str().unwrap()));
        c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
    };
    let (p1, p2) = (spawn(&[&a]), spawn(&[&b, &a]));
    let (o1, o2) = (p1.wait_with_output().unwrap(), p2.wait_with_output().unwrap());
    let (r1, r2) = (ok(&o1), ok(&o2));
    assert_eq!(r1.as_array().unwrap().len(), 1);
    assert_eq!(r2.as_array().unwrap().len(), 2);

    // Again: nothing written.
    let again = ok(&stretchcap(&["archive", "push", "--to", to, "--json", a.to_str().unwrap(), b.to_str().unwrap()]));
    for s in again.as_array().unwrap() {
        assert_eq!(s["already_archived"], true, "{s}");
    }

    // query --json and the Python reader count what inspect counts, per session and stream.
    let counted = ok(&stretchcap(&[
        "query",
        "--archive",
        to,
        "--json",
        "SELECT session_id, count(*) AS n FROM cell_frames GROUP BY session_id ORDER BY session_id",
    ]));
    let python = {
        let repo = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
        let out = Command::new("python3")
            .arg(format!("{repo}/tests/python/archive_read.py"))
            .arg(to)
            .output()
            .unwrap_or_else(|e| panic!("cannot run python3 ({e}); run scripts/install.sh"));
        assert!(
            out.status.success(),
            "archive_read.py (scripts/install.sh installs deltalake):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    for (dir, id) in [(&a, "take-a"), (&b, "take-b")] {
        let rows = inspected(dir);
        let row = counted.as_array().unwrap().iter().find(|r| r["session_id"] == id).unwrap();
        assert_eq!(row["n"].as_u64(), rows.get("cell_frames").copied(), "{id}");
        for (stream, n) in &rows {
            if *n == 0 {
                continue;
            }
            assert_eq!(python["streams"][stream][id].as_u64(), Some(*n), "{id} {stream}");
        }
    }
    let board1 =
        ok(&stretchcap(&["query", "--archive", to, "--json", r#"SELECT count(*) AS n FROM "cell_frames.board1""#]));
    assert_eq!(board1[0]["n"].as_u64(), inspected(&b).get("cell_frames.board1").copied(), "{board1}");
    let sessions = python["sessions"].as_array().unwrap();
    assert_eq!(sessions.len(), 2, "{sessions:?}");
    assert!(sessions.iter().all(|s| s["rig"] == "bench-rig" && s["kind"] == "simulation"), "{sessions:?}");
    assert!(sessions.iter().all(|s| s["layout_name"].is_string() && s["layout_sha256"].as_str().unwrap().len() == 64));

    // The table for the terminal names its columns.
    let table =
        stretchcap(&["query", "--archive", to, "SELECT session_id, rows_total FROM sessions ORDER BY session_id"]);
    let text = String::from_utf8(table.stdout).unwrap();
    assert!(text.contains("session_id") && text.contains("take-b"), "{text}");
}

#[test]
fn bad_sessions_and_queries_are_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let to = tmp.path().join("archive");
    let missing = tmp.path().join("no-such-take");
    let o = stretchcap(&["archive", "push", "--to", to.to_str().unwrap(), missing.to_str().unwrap()]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("no-such-take"), "{e}");

    let o = stretchcap(&["query", "--archive", to.to_str().unwrap(), "SELECT * FROM nowhere"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("nowhere"), "{e}");

    let o = stretchcap(&["archive", "push", "--to", "ftp://host/x", missing.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("`ftp` scheme"));
}

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn get_json(url: &str) -> serde_json::Value {
    let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
    serde_json::from_str(&agent.get(url).call().unwrap().body_mut().read_to_string().unwrap()).unwrap()
}

fn get_text(url: &str) -> String {
    let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
    agent.get(url).call().unwrap().body_mut().read_to_string().unwrap()
}

fn wait_until(what: &str, secs: u64, mut ok: impl FnMut() -> bool) {
    let start = std::time::Instant::now();
    while !ok() {
        assert!(start.elapsed().as_secs() < secs, "{what}: not within {secs} s");
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
}

/// Every file of a session with its bytes, to show a push left it as it was.
fn files_of(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Kills the service if the test fails before it is stopped.
struct Served(std::process::Child);

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `serve` with `[archive]`: a session closed while the archive cannot be written is
/// reported pending and failing in `/health` and `/metrics`, retried, and pushed once the
/// archive comes back; the local session is left byte for byte as it was.
#[test]
fn serve_pushes_each_closed_session_and_retries_until_the_archive_comes_back() {
    use std::io::BufRead as _;
    let tmp = tempfile::tempdir().unwrap();
    // The archive's parent is a file at first: nothing can be written under it.
    let blocker = tmp.path().join("nas");
    std::fs::write(&blocker, b"not mounted").unwrap();
    let archive = blocker.join("archive");
    let layout = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let config = tmp.path().join("lab.toml");
    std::fs::write(
        &config,
        format!(
            "[session]\nname = \"lab\"\noutput_dir = \"sessions\"\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {:?}\nbaud = 921600\n\n[sources.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\ncommand_port = {}\ndata_port = 0\n\n[emulators]\nscenario = \"wrist\"\nseed = 5\nrun_s = 40\nmocap_data_port = {}\n\n[archive]\nurl = {:?}\nrig = \"rig-7\"\nretry_s = 0.5\nretry_max_s = 1.0\n",
            layout.display().to_string(),
            tmp.path().join("board-tty").display().to_string(),
            free_port(),
            free_port(),
            archive.display().to_string(),
        ),
    )
    .unwrap();
    let mut child = bin()
        .args(["serve", "--config", config.to_str().unwrap(), "--listen", "127.0.0.1:0"])
        .env_remove("STRETCHCAP_TOKEN")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let service = Served(child);
    let url = line.trim().to_string();
    assert!(url.starts_with("http://"), "serve printed {url:?}");
    let ctl = |args: &[&str]| {
        let o = bin().args(["ctl", "--server", &url]).args(args).env_remove("STRETCHCAP_TOKEN").output().unwrap();
        assert!(o.status.success(), "ctl {args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    wait_until("the board sending", 30, || get_json(&format!("{url}/health"))["sources"]["board"]["connected"] == true);
    let id = ctl(&["start", "--subject", "P9"]).trim().to_string();
    std::thread::sleep(std::time::Duration::from_secs(3));
    ctl(&["stop", &id]);
    let session = tmp.path().join("sessions").join(&id);
    let before = files_of(&session);

    wait_until("the failing push reported", 30, || {
        let a = &get_json(&format!("{url}/health"))["archive"];
        a["failing"][&id].is_string() && a["pending"] == serde_json::json!([id]) && a["failures"].as_u64() >= Some(1)
    });
    let metrics = get_text(&format!("{url}/metrics"));
    assert!(metrics.contains("stretchcap_archive_pending 1"), "{metrics}");
    assert!(metrics.contains("stretchcap_archive_failing 1"), "{metrics}");
    let health = get_json(&format!("{url}/health"));
    assert!(health["archive"]["failing"][&id].as_str().unwrap().contains("nas"), "{health}");

    // The archive comes back.
    std::fs::remove_file(&blocker).unwrap();
    wait_until("the push after the archive came back", 30, || {
        let a = &get_json(&format!("{url}/health"))["archive"];
        a["pending"] == serde_json::json!([]) && a["pushed"] == 1 && a["failing"] == serde_json::json!({})
    });
    assert!(get_text(&format!("{url}/metrics")).contains("stretchcap_archive_pushed_total 1"));
    drop(service);

    assert_eq!(files_of(&session), before, "the local session is left as it was");
    let rows = inspected(&session);
    let to = archive.to_str().unwrap();
    let q = format!("SELECT count(*) AS n FROM cell_frames WHERE session_id = '{id}'");
    let counted = ok(&stretchcap(&["query", "--archive", to, "--json", &q]));
    assert_eq!(counted[0]["n"].as_u64(), rows.get("cell_frames").copied());
    let cat = ok(&stretchcap(&["query", "--archive", to, "--json", "SELECT session_id, rig, subject FROM sessions"]));
    assert_eq!(cat, serde_json::json!([{"session_id": id, "rig": "rig-7", "subject": "P9"}]));
}

/// An S3-compatible server for the test: moto's server mode (`pip install "moto[server]"`,
/// scripts/install.sh), on a free loopback port, stopped when dropped.
struct S3Server {
    child: std::process::Child,
    endpoint: String,
}

impl S3Server {
    fn start() -> S3Server {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let child = Command::new("python3")
            .args(["-m", "moto.server", "-H", "127.0.0.1", "-p", &port.to_string()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start moto's server ({e}); scripts/install.sh installs it"));
        let endpoint = format!("http://127.0.0.1:{port}");
        let server = S3Server { child, endpoint };
        wait_until("moto's server answering", 60, || std::net::TcpStream::connect(("127.0.0.1", port)).is_ok());
        server
    }

    /// Creates `bucket` (S3's `PUT /BUCKET`).
    fn bucket(&self, bucket: &str) {
        let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
        let r = agent.put(&format!("{}/{bucket}", self.endpoint)).send_empty().unwrap();
        assert!(r.status().is_success(), "creating bucket {bucket}: {}", r.status());
    }

    /// The environment an S3 client of this server needs.
    fn env(&self, c: &mut Command) {
        c.env("AWS_ENDPOINT_URL", &self.endpoint)
            .env("AWS_ACCESS_KEY_ID", "test")
            .env("AWS_SECRET_ACCESS_KEY", "test")
            .env("AWS_REGION", "us-east-1")
            .env("AWS_ALLOW_HTTP", "true")
            .env_remove("AWS_PROFILE");
    }
}

impl Drop for S3Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The `s3://` path against a real S3 protocol server: two processes push at once into one
/// bucket, a push again writes nothing, and `query` reads the bucket in place.
#[test]
fn an_s3_archive_takes_concurrent_pushes_once_and_is_queried_in_place() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("take-a"), tmp.path().join("take-b"));
    simulate(&a, "1");
    simulate(&b, "2");
    let s3 = S3Server::start();
    s3.bucket("lab");
    let to = "s3://lab/archive";
    let spawn = |sessions: &[&Path]| {
        let mut c = bin();
        s3.env(&mut c);
        c.args(["archive", "push", "--to", to, "--json"]);
        c.args(sessions.iter().map(|s| s.to_str().unwrap()));
        c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
    };
    let (p1, p2) = (spawn(&[&a, &b]), spawn(&[&b, &a]));
    ok(&p1.wait_with_output().unwrap());
    ok(&p2.wait_with_output().unwrap());
    let again = ok(&spawn(&[&a]).wait_with_output().unwrap());
    assert_eq!(again[0]["already_archived"], true, "{again}");

    let mut q = bin();
    s3.env(&mut q);
    q.args(["query", "--archive", to, "--json"]);
    q.arg("SELECT session_id, count(*) AS n FROM cell_frames GROUP BY session_id ORDER BY session_id");
    let counted = ok(&q.output().unwrap());
    let got: Vec<(String, u64)> = counted
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["session_id"].as_str().unwrap().to_string(), r["n"].as_u64().unwrap()))
        .collect();
    let want: Vec<(String, u64)> =
        [(&a, "take-a"), (&b, "take-b")].iter().map(|(d, id)| (id.to_string(), inspected(d)["cell_frames"])).collect();
    assert_eq!(got, want);
    let mut q = bin();
    s3.env(&mut q);
    q.args(["query", "--archive", to, "--json", "SELECT count(*) AS n FROM sessions"]);
    assert_eq!(ok(&q.output().unwrap())[0]["n"], 2);
}

/// `train --archive --where`: the sessions a predicate selects are rebuilt from the archive
/// and give the model that the session folders give (linear regression: the same rows, the
/// same fit, to the digit); a predicate that selects nothing is refused by name.
#[test]
fn a_model_trained_from_the_archive_is_the_model_trained_from_the_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("take-a"), tmp.path().join("take-b"));
    for (dir, seed) in [(&a, "3"), (&b, "4")] {
        ok(&stretchcap(&[
            "simulate",
            "--scenario",
            "wrist",
            "--duration",
            "20",
            "--seed",
            seed,
            "--no-c3d",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ]));
        ok(&stretchcap(&["label", dir.to_str().unwrap(), "--fill", "--quiet"]));
    }
    let archive = tmp.path().join("archive");
    let to = archive.to_str().unwrap();
    ok(&stretchcap(&["archive", "push", "--to", to, "--json", a.to_str().unwrap(), b.to_str().unwrap()]));

    let local = tmp.path().join("m-local");
    let fitted = ok(&stretchcap(&[
        "train",
        a.to_str().unwrap(),
        "--model",
        "linear",
        "--out",
        local.to_str().unwrap(),
        "--json",
    ]));
    let remote = tmp.path().join("m-archive");
    let from_archive = ok(&stretchcap(&[
        "train",
        "--archive",
        to,
        "--where",
        "session_id = 'take-a'",
        "--model",
        "linear",
        "--out",
        remote.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(from_archive["train_rows"], fitted["train_rows"]);
    assert_eq!(from_archive["validation_rows"], fitted["validation_rows"]);
    assert_eq!(from_archive["validation_mean_mm"], fitted["validation_mean_mm"], "{from_archive} vs {fitted}");
    let rebuilt = tmp.path().join("m-archive.sessions/take-a");
    assert!(rebuilt.join("manifest.json").is_file());
    for stream in ["synced_frames", "labeled_frames"] {
        assert_eq!(inspected(&rebuilt)[stream], inspected(&a)[stream], "{stream}");
    }

    let o = stretchcap(&[
        "train",
        "--archive",
        to,
        "--where",
        "subject = 'nobody'",
        "--model",
        "linear",
        "--out",
        tmp.path().join("m-none").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("no session") && e.contains("nobody"), "{e}");
}
