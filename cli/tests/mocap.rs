//! `stretchcap mocap discover` against two real emulated NatNet servers on loopback: one
//! streaming NatNet 3.0 by unicast (Motive 2.x), one 4.1 by multicast (Motive 3.x's default).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code

use std::process::{Child, Command, Stdio};
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_stretchcap");

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Kills the emulator when the test ends.
struct Emulator(Child);

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn emulator(command: u16, data: u16, natnet: &str, multicast: Option<&str>) -> Emulator {
    let mut cmd = Command::new(EXE);
    cmd.args(["sim", "mocap", "--scenario", "wrist", "--seed", "3", "--duration", "30", "--natnet", natnet]);
    cmd.args(["--command", &format!("127.0.0.1:{command}"), "--data", &format!("127.0.0.1:{data}")]);
    if let Some(m) = multicast {
        cmd.args(["--multicast", m]);
    }
    Emulator(cmd.stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap())
}

#[test]
fn discover_lists_each_server_with_its_version_and_where_its_frames_go() {
    let (c1, d1, c2, d2) = (free_udp_port(), free_udp_port(), free_udp_port(), free_udp_port());
    let _old = emulator(c1, d1, "3.0", None);
    let group = format!("239.255.42.99:{d2}");
    let _new = emulator(c2, d2, "4.1", Some(&group));
    std::thread::sleep(Duration::from_millis(800));
    let o = Command::new(EXE)
        .args(["mocap", "discover", "--to", &format!("127.0.0.1:{c1}"), "--to", &format!("127.0.0.1:{c2}")])
        .args(["--wait-ms", "1500", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let found: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let found = found.as_array().unwrap();
    assert_eq!(found.len(), 2, "{found:?}");
    let at = |port: u16| found.iter().find(|s| s["address"] == format!("127.0.0.1:{port}")).unwrap();
    assert_eq!(at(c1)["natnet_version"], "3.0");
    assert_eq!(at(c1)["data_port"], d1);
    assert!(at(c1)["multicast_group"].is_null());
    assert_eq!(at(c2)["natnet_version"], "4.1");
    assert_eq!(at(c2)["multicast_group"], "239.255.42.99");
    assert_eq!(at(c2)["data_port"], d2);

    // The table a person reads, and nobody at an empty port.
    let o = Command::new(EXE).args(["mocap", "discover", "--to", &format!("127.0.0.1:{c2}")]).output().unwrap();
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("multicast 239.255.42.99") && table.contains("4.1"), "{table}");
    let o = Command::new(EXE)
        .args(["mocap", "discover", "--to", &format!("127.0.0.1:{}", free_udp_port()), "--wait-ms", "300"])
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no NatNet server answered"), "{o:?}");
}
