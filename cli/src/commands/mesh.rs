//! `stretchcap mesh deform`: the deformations of `stretchcap-deform` on any triangle mesh.

use stretchcap_workflows::mesh::{DeformSpec, deform};

use super::stdout::{JsonFlag, emit_json};

/// Mesh tools.
#[derive(clap::Subcommand, Debug)]
pub enum MeshCommand {
    /// Deform a mesh so that some vertices go to given positions.
    Deform {
        #[command(flatten)]
        spec: DeformSpec,
        #[command(flatten)]
        json: JsonFlag,
    },
}

/// Runs `mesh`.
pub fn run(cmd: MeshCommand) -> anyhow::Result<()> {
    let MeshCommand::Deform { spec: args, json } = cmd;
    let d = deform(&args)?;
    if json.json {
        return emit_json(
            &serde_json::json!({"out": args.out, "method": format!("{:?}", args.method).to_lowercase(), "iterations": args.iterations, "result": d}),
        );
    }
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
