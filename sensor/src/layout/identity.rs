//! Fingerprints that tie a trained model to the sensor it was trained for.

use sha2::{Digest, Sha256};

use super::Layout;

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl Layout {
    /// SHA-256 of the layout's specification as canonical JSON: the same strips, cells and
    /// markers give the same hash whatever the TOML's comments or formatting.
    pub fn layout_sha256(&self) -> String {
        let json = serde_json::to_vec(&self.spec).unwrap_or_default();
        hex(&Sha256::digest(&json))
    }

    /// SHA-256 of the marker set: the marker cells in order and the three frame markers.
    pub fn markers_sha256(&self) -> String {
        let mut h = Sha256::new();
        for m in self.markers.iter().chain(self.frame.iter()) {
            h.update((*m as u64).to_le_bytes());
        }
        hex(&h.finalize())
    }
}
