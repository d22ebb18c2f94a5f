//! Shared fixtures of the end-to-end tests.

use stretchcap_schemas::streams::{MocapFrame, MocapMarker};
use stretchcap_schemas::{FrameIndex, HostTimeNs};

/// A deterministic mocap frame `i` with `markers` markers (21 on the paper's sensors).
pub fn mocap_frame(i: u64, markers: i32) -> MocapFrame {
    MocapFrame {
        frame: FrameIndex(i),
        mocap_time_s: i as f64 / 240.0,
        host_time_ns: HostTimeNs(i * 4_166_667),
        markers: (0..markers)
            .map(|m| MocapMarker {
                track_id: m,
                x_mm: i as f32 * 0.5,
                y_mm: m as f32,
                z_mm: -(i as f32),
                residual_mm: 0.2,
                labeled: m % 2 == 0,
            })
            .collect(),
    }
}
