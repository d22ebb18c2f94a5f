//! `stretchcap record` end to end: the board emulator on a pty and the mocap emulator on
//! UDP loopback, each its own process, recorded through the real serial and UDP paths.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use std::process::{Command, Stdio};
use std::time::Duration;

use stretchcap_schemas::streams::{CellFrame, MocapFrame, SyncQuality, SyncedFrame};
use stretchcap_sessions::StreamReader;

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

#[test]
fn record_captures_the_emulators_through_pty_and_udp() {
    let exe = env!("CARGO_BIN_EXE_stretchcap");
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("board-tty");
    let (command, data) = (free_udp_port(), free_udp_port());
    let mut board = Command::new(exe)
        .args([
            "sim",
            "board",
            "--scenario",
            "wrist",
            "--seed",
            "3",
            "--duration",
            "9",
            "--link",
            link.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut mocap = Command::new(exe)
        .args(["sim", "mocap", "--scenario", "wrist", "--seed", "3", "--duration", "9"])
        .args(["--command", &format!("127.0.0.1:{command}"), "--data", &format!("127.0.0.1:{data}")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    for _ in 0..100 {
        if link.exists() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let layout = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let config = dir.path().join("lab.toml");
    std::fs::write(
        &config,
        format!(
            "[session]\nname = \"wrist\"\noutput_dir = \"out\"\nlayout = {:?}\n\n[sources.board]\nkind = \"serial\"\nport = {:?}\nbaud = 921600\n\n[sources.mocap]\nkind = \"natnet\"\nserver = \"127.0.0.1\"\ncommand_port = {command}\ndata_port = 0\n",
            layout.display().to_string(),
            link.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("session");
    let o = Command::new(exe)
        .args(["record", "--config", config.to_str().unwrap(), "--duration", "7", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let _ = board.kill();
    let _ = mocap.kill();
    let _ = board.wait();
    let _ = mocap.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cells = StreamReader::<CellFrame>::open(&out).unwrap().read_all().unwrap();
    let frames = StreamReader::<MocapFrame>::open(&out).unwrap().read_all().unwrap();
    let synced = StreamReader::<SyncedFrame>::open(&out).unwrap().read_all().unwrap();
    // About 7 s at ~8 Hz and 240 Hz.
    assert!(cells.len() >= 45, "{} cell frames", cells.len());
    assert!(frames.len() >= 1400, "{} mocap frames", frames.len());
    let good = synced.iter().filter(|f| f.quality == SyncQuality::Good).count();
    assert!(good >= 20, "{good} of {} synchronized frames good", synced.len());
    assert!(cells.iter().all(|c| c.cells_pf.len() == 92));
}
