//! Files from and for other tools, one module per format, no actors and no sessions: each
//! reads a file into the stream rows stretchcap records, or writes rows as a file.
//!
//! * [`c3d`]: C3D files, read ([`c3d::read::import_c3d`]) and written ([`c3d::write::C3dTake`]);
//! * [`motive_csv`]: OptiTrack Motive's CSV export, read;
//! * [`obj`]: Wavefront OBJ meshes, read and written; [`ply`]: ASCII PLY meshes, written;
//! * [`template_csv`]: marker templates (names, rest positions, anchor), read and written;
//! * [`handles_csv`]: mesh handles (`vertex,x,y,z`) for `mesh deform`, read;
//! * [`xdf`]: XDF 1.0 (Lab Streaming Layer's files), written.

pub mod c3d;
pub mod handles_csv;
pub mod motive_csv;
pub mod obj;
pub mod ply;
pub mod template_csv;
pub mod xdf;

pub use c3d::read::{C3dImportError, ImportedTake, import_c3d, parse_c3d};
pub use c3d::write::{C3dExportError, C3dTake};
pub use handles_csv::{HandlesCsvError, parse_handles_csv};
pub use motive_csv::{MotiveCsvError, import_motive_csv, parse_motive_csv};
pub use obj::{ObjError, read_obj, write_obj};
pub use ply::write_ply;
pub use template_csv::{TemplateCsvError, TemplateFile, read_template_csv, write_template_csv};
pub use xdf::{XdfChannel, XdfError, XdfStreamInfo, XdfWriter};
