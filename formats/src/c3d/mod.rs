//! C3D, the format labs exchange mocap data in: [`read`] imports a file as mocap frames,
//! [`write`] exports a take (c3dio underneath both).

pub mod read;
pub mod write;
