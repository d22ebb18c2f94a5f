//! The acquisition stages. Each is a thin actor around `stretchcap-acquire`; its input
//! comes through a typed `Edge`, so a live source (a serial port, a socket) and a replay of
//! a recorded raw stream feed it alike.

pub mod board;
pub mod c3d_source;
pub mod label_take;
pub mod labeler;
pub mod mocap;
pub mod motive_csv_source;
pub mod natnet_source;
pub mod reconstructor;
pub mod replay_source;
pub mod serial_source;
pub mod source_switch;
pub mod synchronizer;
pub mod trainer;
pub mod training_data;
