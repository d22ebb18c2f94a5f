//! `reconstructed_meshes`: the dense sensor mesh reconstructed from predicted markers.

use arrow::datatypes::{DataType, FieldRef};
use serde::{Deserialize, Serialize};

use crate::{HostTimeNs, StreamRecord, field, vec3_field};

/// One reconstructed mesh: vertex positions in the layout mesh's vertex order. Its timing is
/// in `reconstruction_latency`, so that a replay reproduces this stream byte for byte.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReconstructedMesh {
    /// The scan round it was reconstructed from.
    pub round_seq: u64,
    /// Host time of the round.
    pub host_time_ns: HostTimeNs,
    /// Vertex positions in the sensor's local frame.
    pub vertices_mm: Vec<[f32; 3]>,
}

impl StreamRecord for ReconstructedMesh {
    const STREAM: &'static str = "reconstructed_meshes";
    const VERSION: u32 = 1;

    fn fields() -> Vec<FieldRef> {
        vec![
            field("round_seq", DataType::UInt64, false, ""),
            field("host_time_ns", DataType::UInt64, false, "ns"),
            vec3_field("vertices_mm", "mm"),
        ]
    }

    fn host_time_ns(&self) -> u64 {
        self.host_time_ns.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::roundtrip::assert_roundtrip;

    #[test]
    fn roundtrip() {
        assert_roundtrip(vec![ReconstructedMesh {
            round_seq: 3,
            host_time_ns: HostTimeNs(30),
            vertices_mm: vec![[0.0, 0.0, 0.0], [1.0, -1.0, 0.5]],
        }]);
    }
}
