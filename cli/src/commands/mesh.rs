//! `stretchcap mesh deform`: the deformations of `stretchcap-deform` on any triangle mesh.

use stretchcap_workflows::mesh::{DeformSpec, deform};

/// Mesh tools.
#[derive(clap::Subcommand, Debug)]
pub enum MeshCommand {
    /// Deform a mesh so that some vertices go to given positions.
    Deform(DeformSpec),
}

/// Runs `mesh`.
pub fn run(cmd: MeshCommand) -> anyhow::Result<()> {
    let MeshCommand::Deform(args) = cmd;
    let d = deform(&args)?;
    println!(
        "{}: {} vertices, {} handles, ARAP energy {:.4e} → {:.4e} in {} iterations",
        args.out.display(),
        d.vertices,
        d.handles,
        d.energy.0,
        d.energy.1,
        args.iterations
    );
    Ok(())
}
