//! The codec fuzzer, run for a bounded number of executions: no panic (the process would
//! fail), no corrupted board frame accepted.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

#[test]
fn the_decoders_survive_mutated_input() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_fuzz-codecs"))
        .args(["--iterations", "20000", "--seed", "7"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}\n{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["executions"], 20000);
    assert_eq!(v["false_accepts"], 0);
    assert!(v["board_chunks_rejected"].as_u64().unwrap() > 1000, "{v}");
    assert!(v["natnet_errors"].as_u64().unwrap() > 10000, "{v}");
}
