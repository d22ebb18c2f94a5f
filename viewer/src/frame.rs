//! One frame on the viewer's WebSocket, as one binary message: a little-endian `u32` header
//! length, the JSON [`FrameHeader`], zero padding to a multiple of 4 bytes, then `f32`s:
//! the mesh's vertices (`3 · n_vertices`), the cells' area ratios (`n_cells`) and the
//! predicted markers (`3 · n_markers`), all little-endian.

use serde::{Deserialize, Serialize};

/// The frame's JSON part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameHeader {
    /// The scan round.
    pub round_seq: u64,
    /// Its host time, ns.
    pub host_time_ns: u64,
    /// Cells in → mesh out, ms.
    pub latency_ms: f64,
    /// The model's share, ms.
    pub predict_ms: f64,
    /// The deformation's share, ms.
    pub deform_ms: f64,
    /// Vertices that follow.
    pub n_vertices: usize,
    /// Cell area ratios that follow (0 if the round's cells were not seen).
    pub n_cells: usize,
    /// Predicted markers that follow.
    pub n_markers: usize,
    /// Labeled mocap markers in the sensor's local frame (the latest labeled round), if any.
    pub mocap: Vec<[f32; 3]>,
    /// The round those mocap markers are from (labeling waits for the mocap, so it lags).
    pub mocap_round: Option<u64>,
    /// Frames this viewer could not send to a slow page, so far.
    pub dropped: u64,
}

/// Encodes a frame.
pub fn encode_frame(header: &FrameHeader, vertices: &[[f32; 3]], area_ratio: &[f32], markers: &[[f32; 3]]) -> Vec<u8> {
    let json = serde_json::to_vec(header).unwrap_or_default();
    let pad = (4 - (4 + json.len()) % 4) % 4;
    let floats = 3 * vertices.len() + area_ratio.len() + 3 * markers.len();
    let mut out = Vec::with_capacity(4 + json.len() + pad + 4 * floats);
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend(std::iter::repeat_n(0u8, pad));
    for v in vertices.iter().flatten().chain(area_ratio).chain(markers.iter().flatten()) {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Decodes a frame: header, vertices, area ratios, markers (what the page does, for tests).
#[allow(clippy::type_complexity)]
pub fn decode_frame(bytes: &[u8]) -> Result<(FrameHeader, Vec<[f32; 3]>, Vec<f32>, Vec<[f32; 3]>), String> {
    let len = bytes.get(..4).ok_or("frame shorter than its length word")?;
    let len = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
    let json = bytes.get(4..4 + len).ok_or("frame shorter than its header")?;
    let header: FrameHeader = serde_json::from_slice(json).map_err(|e| format!("frame header: {e}"))?;
    let start = 4 + len + (4 - (4 + len) % 4) % 4;
    let floats: Vec<f32> = bytes
        .get(start..)
        .ok_or("frame has no body")?
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let (nv, nc, nm) = (3 * header.n_vertices, header.n_cells, 3 * header.n_markers);
    if floats.len() != nv + nc + nm {
        return Err(format!("frame body has {} floats; the header announces {}", floats.len(), nv + nc + nm));
    }
    let triples = |s: &[f32]| s.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>();
    Ok((header.clone(), triples(&floats[..nv]), floats[nv..nv + nc].to_vec(), triples(&floats[nv + nc..])))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_decodes_to_what_was_encoded() {
        for mocap in [vec![], vec![[1.0, 2.0, 3.0]]] {
            let h = FrameHeader {
                round_seq: 7,
                host_time_ns: 9,
                latency_ms: 4.5,
                predict_ms: 1.0,
                deform_ms: 3.0,
                n_vertices: 2,
                n_cells: 3,
                n_markers: 1,
                mocap,
                mocap_round: None,
                dropped: 0,
            };
            let bytes = encode_frame(&h, &[[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], &[1.0, 1.1, 0.9], &[[6.0, 7.0, 8.0]]);
            let body = (4 + serde_json::to_vec(&h).map_or(0, |j| j.len())).next_multiple_of(4);
            assert_eq!(bytes.len(), body + 4 * 12);
            let (h2, v, a, m) = decode_frame(&bytes).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                (h2, v, a, m),
                (h, vec![[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], vec![1.0, 1.1, 0.9], vec![[6.0, 7.0, 8.0]])
            );
        }
    }
}
