//! `stretchcap mesh deform`: the deformations of `stretchcap-deform` on any triangle mesh.

use std::path::PathBuf;

use crate::Context;
use stretchcap_deform::TriMesh;
use stretchcap_deform::arap::{Arap, Handle};
use stretchcap_deform::subspace::{HandleTarget, SubspaceArap, SubspaceParams};

/// The deformation methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Method {
    /// As-rigid-as-possible over every vertex (sparse Cholesky per constraint set).
    Arap,
    /// ARAP in the subspace of the handles' biharmonic coordinates (Wang et al. 2015).
    Biharmonic,
}

/// Arguments of `mesh deform`.
#[derive(Debug)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct DeformSpec {
    /// The rest mesh (Wavefront OBJ).
    #[cfg_attr(feature = "clap", arg(long))]
    pub mesh: PathBuf,
    /// The constraints: CSV with a `vertex,x,y,z` header, one row per constrained vertex
    /// (vertex from 0, in the OBJ's `v` order).
    #[cfg_attr(feature = "clap", arg(long))]
    pub handles: PathBuf,
    /// The method.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = Method::Arap))]
    pub method: Method,
    /// Local–global iterations.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 20))]
    pub iterations: usize,
    /// The deformed mesh (OBJ).
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: PathBuf,
}

fn read_handles(path: &std::path::Path, vertices: usize) -> crate::Result<Vec<Handle>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(stretchcap_formats::parse_handles_csv(&bytes, &path.display().to_string(), vertices)?)
}

/// A deformed mesh, written.
#[derive(Debug, serde::Serialize)]
pub struct Deformed {
    /// Its vertices.
    pub vertices: usize,
    /// The handles it was moved by.
    pub handles: usize,
    /// ARAP energy before and after.
    pub energy: (f64, f64),
}

/// Deforms `args.mesh` by `args.handles` and writes it to `args.out`.
pub fn deform(args: &DeformSpec) -> crate::Result<Deformed> {
    let text = std::fs::read_to_string(&args.mesh).with_context(|| format!("reading {}", args.mesh.display()))?;
    let mesh = stretchcap_formats::read_obj(&text, &args.mesh.display().to_string())?;
    let handles = read_handles(&args.handles, mesh.len())?;
    let (positions, energies) = match args.method {
        Method::Arap => {
            let s = Arap::new(&mesh).solve(&handles, None, args.iterations)?;
            (s.positions, s.energies)
        }
        Method::Biharmonic => {
            let vertices: Vec<u32> = handles.iter().map(|h| h.vertex).collect();
            let mut model = SubspaceArap::new(&mesh, &vertices, SubspaceParams::default())?;
            let targets: Vec<HandleTarget> =
                handles.iter().enumerate().map(|(k, h)| HandleTarget { handle: k, position: h.position }).collect();
            let s = model.solve(&targets, None, args.iterations)?;
            (model.positions(&s.transforms), s.energies)
        }
    };
    let out = TriMesh { vertices: positions, triangles: mesh.triangles };
    let text = stretchcap_formats::write_obj(&out.vertices, &out.triangles, None, Some(6));
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    Ok(Deformed {
        vertices: out.vertices.len(),
        handles: handles.len(),
        energy: (energies.first().copied().unwrap_or(0.0), energies.last().copied().unwrap_or(0.0)),
    })
}
