//! The browser viewer driven by headless Chromium (Debian's `chromium`, which `.ci/run`
//! installs): a replay with `--view` serves the page, the page loads three.js from the
//! local npm install, receives frames over the WebSocket and draws a non-empty canvas, and
//! reports what it drew to `/api/report`. A screenshot is taken (and copied to
//! `docs/figures/viewer.png` when `STRETCHCAP_UPDATE_DOCS=1`).

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn run(exe: &str, args: &[&str]) {
    let o = Command::new(exe).args(args).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// `GET path` on `addr`; the body.
fn get(addr: &str, path: &str) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    text.split_once("\r\n\r\n").map(|(_, b)| b.to_string()).unwrap_or_default()
}

/// `POST path` (no body) on `addr`; the status line and the body.
fn post(addr: &str, path: &str) -> (String, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(s, "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n").unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or_default();
    (head.lines().next().unwrap_or_default().to_string(), body.to_string())
}

fn chromium() -> Command {
    let mut c = Command::new("chromium");
    c.args(["--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
        .args(["--window-size=1280,800", "--no-first-run"])
        .arg(format!("--user-data-dir={}", tempfile::tempdir().unwrap().keep().display()));
    c
}

#[test]
fn the_viewer_page_receives_frames_and_draws_the_mesh() {
    let exe = env!("CARGO_BIN_EXE_stretchcap");
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("take");
    let (sd, model) = (s.to_str().unwrap(), dir.path().join("model"));
    run(
        exe,
        &["simulate", "--scenario", "elbow", "--duration", "30", "--seed", "2", "--no-c3d", "--quiet", "--out", sd],
    );
    run(exe, &["label", sd, "--fill", "--quiet"]);
    run(exe, &["train", sd, "--model", "linear", "--quiet", "--out", model.to_str().unwrap()]);

    let out = dir.path().join("replay");
    let mut replay = Command::new(exe)
        .args(["replay", sd, "--out", out.to_str().unwrap(), "--model", model.to_str().unwrap()])
        .args(["--view", "127.0.0.1:0", "--speed", "1", "--quiet"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(replay.stderr.take().unwrap()).lines();
    let addr = loop {
        let line = lines.next().expect("replay ended before serving the viewer").unwrap();
        if let Some(rest) = line.strip_prefix("viewer at http://") {
            break rest.trim_end_matches('/').to_string();
        }
    };
    std::thread::spawn(move || lines.for_each(drop));
    let scene: serde_json::Value = serde_json::from_str(&get(&addr, "/api/scene")).unwrap();
    assert_eq!(scene["mode"], "replay");
    assert_eq!(scene["cells"], 92);
    // The page's `z` ("hold still, re-zero") asks the server, which refuses it in a replay:
    // the rounds are the recording's.
    let (status, body) = post(&addr, "/api/rezero");
    assert!(status.contains(" 409 ") && body.contains("live session"), "{status}: {body}");

    // With a debugging port, headless Chromium keeps the page open until it is killed.
    let mut page = chromium()
        .arg("--remote-debugging-port=0")
        .arg(format!("http://{addr}/"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("headless Chromium is needed for this test: apt-get install -y chromium (scripts/install.sh does)");
    let started = Instant::now();
    let report = loop {
        std::thread::sleep(Duration::from_millis(500));
        let r: serde_json::Value = serde_json::from_str(&get(&addr, "/api/report")).unwrap_or_default();
        let (frames, drawn) = (r["frames"].as_u64().unwrap_or(0), r["drawn_pixels"].as_u64().unwrap_or(0));
        if frames >= 10 && drawn > 5_000 {
            break r;
        }
        assert!(started.elapsed() < Duration::from_secs(25), "the page reported {r} within 25 s");
    };
    let _ = page.kill();
    let _ = page.wait();
    eprintln!("the page reported {report}");
    let (w, h) = (report["width"].as_u64().unwrap(), report["height"].as_u64().unwrap());
    assert!(w >= 800 && h >= 600, "the 3D view is {w} × {h}");
    // The mesh covers a real part of the view, not a few stray pixels.
    assert!(report["drawn_pixels"].as_u64().unwrap() * 50 > w * h, "{report}");

    let shot = dir.path().join("viewer.png");
    let o = chromium()
        .args(["--virtual-time-budget=4000", &format!("--screenshot={}", shot.display())])
        .arg(format!("http://{addr}/"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = std::fs::read(&shot).unwrap();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 20_000, "screenshot of {} bytes", png.len());
    if std::env::var_os("STRETCHCAP_UPDATE_DOCS").is_some() {
        let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/figures/viewer.png");
        std::fs::write(docs, &png).unwrap();
    }
    let _ = replay.kill();
    let _ = replay.wait();
}
