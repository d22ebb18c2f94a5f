//! A mutation fuzzer for the two decoders that face the outside world: the board's wire
//! codec and the NatNet decoder. It starts from valid packets of a simulated take and feeds
//! the decoders bit flips, inserted and deleted bytes, truncations and splices, in random
//! chunkings. A panic is a failure; so is a board frame accepted that was never sent.
//!
//! `fuzz-codecs [--iterations N] [--seconds S] [--seed K]` prints a JSON summary. cargo-fuzz
//! needs a nightly toolchain and this project builds on stable, hence this equivalent.

use std::collections::HashSet;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stretchcap_protocol::board::{BoardDecoder, Decoded};
use stretchcap_protocol::natnet::{self, NatNetVersion};
use stretchcap_sensor::Layout;
use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sim::scenario::spec::ScenarioSpec;
use stretchcap_sim::{Scenario, World, WorldEvent, WorldParams};

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

/// Valid packets to start from: board frames and NatNet datagrams.
type Corpus = (Vec<Vec<u8>>, Vec<Vec<u8>>);

fn corpus() -> Result<Corpus, String> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config");
    let scenario = std::fs::read_to_string(root.join("scenarios/wrist.toml")).map_err(|e| e.to_string())?;
    let spec: ScenarioSpec = toml::from_str(&scenario).map_err(|e| e.to_string())?;
    let layout_text = std::fs::read_to_string(root.join("sensors/prototype-92.toml")).map_err(|e| e.to_string())?;
    let layout = Layout::from_toml(&layout_text, "prototype-92.toml").map_err(|e| e.to_string())?;
    let mesh = build_mesh(&layout, MeshParams::default()).map_err(|e| e.to_string())?;
    let s = Scenario::new(spec, &layout, mesh, 1, 2.0).map_err(|e| e.to_string())?;
    let (mut serial, mut udp) = (Vec::new(), Vec::new());
    for e in World::new(s, &layout, WorldParams::default(), 1) {
        match e {
            WorldEvent::Serial { bytes, .. } => serial.push(bytes),
            WorldEvent::Natnet { bytes, .. } => udp.push(bytes),
            _ => {}
        }
    }
    Ok((serial, udp))
}

fn mutate(rng: &mut ChaCha8Rng, base: &[u8], other: &[u8]) -> Vec<u8> {
    let mut v = base.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        match rng.random_range(0..6) {
            0 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                v[i] ^= 1 << rng.random_range(0..8);
            }
            1 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                v[i] = rng.random();
            }
            2 => {
                let i = rng.random_range(0..=v.len());
                v.insert(i, rng.random());
            }
            3 if !v.is_empty() => {
                v.remove(rng.random_range(0..v.len()));
            }
            4 => v.truncate(rng.random_range(0..=v.len())),
            _ => {
                let cut = rng.random_range(0..=v.len());
                let from = rng.random_range(0..=other.len());
                v.truncate(cut);
                v.extend_from_slice(&other[from..]);
            }
        }
    }
    v
}

fn main() -> std::process::ExitCode {
    let iterations: u64 = arg("--iterations").and_then(|s| s.parse().ok()).unwrap_or(u64::MAX);
    let seconds: f64 = arg("--seconds").and_then(|s| s.parse().ok()).unwrap_or(if iterations == u64::MAX {
        10.0
    } else {
        f64::INFINITY
    });
    let seed: u64 = arg("--seed").and_then(|s| s.parse().ok()).unwrap_or(1);
    let (serial, udp) = match corpus() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("fuzz-codecs: building the corpus: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let sent: HashSet<Vec<u8>> = serial.iter().cloned().collect();
    let versions = [(3, 0), (3, 1), (4, 0), (4, 1)].map(|(major, minor)| NatNetVersion { major, minor });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let start = Instant::now();
    let (mut execs, mut board_frames, mut board_rejected, mut natnet_errors, mut false_accepts) =
        (0u64, 0u64, 0u64, 0u64, 0u64);
    let mut decoder = BoardDecoder::default();
    while execs < iterations && start.elapsed().as_secs_f64() < seconds {
        // A stream of a few mutated board frames in random chunks.
        let mut stream = Vec::new();
        for _ in 0..rng.random_range(1..6) {
            let (a, b) = (&serial[rng.random_range(0..serial.len())], &serial[rng.random_range(0..serial.len())]);
            stream.extend(if rng.random_bool(0.7) { mutate(&mut rng, a, b) } else { a.clone() });
        }
        let mut at = 0;
        while at < stream.len() {
            let n = rng.random_range(1..=64).min(stream.len() - at);
            for d in decoder.push(&stream[at..at + n]) {
                match d {
                    Decoded::Frame(f) => {
                        board_frames += 1;
                        // A corrupted frame accepted would re-encode to bytes never sent.
                        if !sent.contains(&f.encode()) {
                            false_accepts += 1;
                        }
                    }
                    _ => board_rejected += 1,
                }
            }
            at += n;
        }
        let (a, b) = (&udp[rng.random_range(0..udp.len())], &udp[rng.random_range(0..udp.len())]);
        let packet = mutate(&mut rng, a, b);
        for v in versions {
            if natnet::decode_packet(&packet, v).is_err() {
                natnet_errors += 1;
            }
        }
        execs += 1;
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{{\"executions\":{execs},\"seconds\":{secs:.2},\"executions_per_s\":{:.0},\"board_frames_accepted\":{board_frames},\"board_chunks_rejected\":{board_rejected},\"natnet_errors\":{natnet_errors},\"false_accepts\":{false_accepts}}}",
        execs as f64 / secs.max(1e-9)
    );
    if false_accepts > 0 { std::process::ExitCode::FAILURE } else { std::process::ExitCode::SUCCESS }
}
