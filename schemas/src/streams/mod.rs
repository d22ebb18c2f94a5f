//! One module per stream the pipeline carries.

mod baseline;
mod board;
mod cells;
mod clocks;
mod events;
mod labels;
mod latency;
mod meshes;
mod mocap;
mod predictions;
mod raw;
mod synced;
mod training;
mod truth;

pub use baseline::BaselineCorrection;
pub use board::BoardReading;
pub use cells::CellFrame;
pub use clocks::ClockEstimate;
pub use events::{EventKind, PipelineEvent};
pub use labels::{LabelAssignment, LabelStatus, LabeledFrame};
pub use latency::ReconstructionLatency;
pub use meshes::ReconstructedMesh;
pub use mocap::{MocapFrame, MocapMarker};
pub use predictions::ModelPrediction;
pub use raw::{RawDatagram, RawSerialChunk};
pub use synced::{SyncQuality, SyncedFrame, SyncedMarker};
pub use training::TrainingEpoch;
pub use truth::{TruthClock, TruthFault, TruthMocapFrame, TruthRound, TruthTrack};

#[cfg(test)]
pub(crate) mod roundtrip {
    use crate::{StreamRecord, from_batch, schema_of, serde_columns, to_batch};

    /// Rows → batch → rows gives the same rows, and the batch carries the stream's schema;
    /// a stream that builds its own columns builds serde_arrow's arrays, empty or not.
    pub fn assert_roundtrip<R: StreamRecord + PartialEq + std::fmt::Debug>(rows: Vec<R>) {
        let batch = match to_batch(&rows) {
            Ok(b) => b,
            Err(e) => panic!("to_batch failed: {e}"),
        };
        let fields = schema_of::<R>().fields().to_vec();
        for rows in [&rows[..], &[]] {
            if let Some(direct) = R::columns(rows, &fields) {
                let direct = direct.unwrap_or_else(|e| panic!("columns failed: {e}"));
                let serde = serde_columns(rows, &fields).unwrap_or_else(|e| panic!("serde_arrow failed: {e}"));
                assert_eq!(direct.len(), serde.len());
                for ((d, s), f) in direct.iter().zip(&serde).zip(&fields) {
                    assert_eq!(d.data_type(), s.data_type(), "column {}", f.name());
                    assert_eq!(d.to_data(), s.to_data(), "column {}", f.name());
                }
            }
        }
        assert_eq!(batch.num_rows(), rows.len());
        assert_eq!(batch.schema(), schema_of::<R>());
        let back: Vec<R> = match from_batch(&batch) {
            Ok(b) => b,
            Err(e) => panic!("from_batch failed: {e}"),
        };
        assert_eq!(back, rows);
    }
}
