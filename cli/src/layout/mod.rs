//! `stretchcap layout check|mesh|matrix|export|ghosting FILE`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Serialize;
use stretchcap_formats::{write_obj, write_ply};
use stretchcap_sensor::{CellSolver, Layer, Layout, MeshParams, Readout, build_mesh, export, naive};

use crate::commands::stdout::emit_json;

/// The comment line of an exported sensor mesh.
const REST_MESH: &str = "stretchcap sensor mesh (rest shape, mm)";

/// `layout` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum LayoutCommand {
    /// Validate a layout and report its cells, readout rank and condition, and mesh size.
    Check {
        /// The layout TOML.
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the rest-shape mesh as OBJ or PLY (by the output's extension).
    Mesh {
        /// The layout TOML.
        file: PathBuf,
        /// The output file (`.obj` or `.ply`).
        #[arg(long)]
        out: PathBuf,
        /// Longest outline edge and triangle size bound, mm.
        #[arg(long, default_value_t = 10.0)]
        max_edge: f64,
        /// Print what was written as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the readout matrix M as CSV: step, source strips, 0/1 per cell.
    Matrix {
        /// The layout TOML.
        file: PathBuf,
        /// The CSV file.
        #[arg(long)]
        out: PathBuf,
        /// Print what was written as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write what a real sensor needs: the firmware's switching schedule (CSV and JSON) and
    /// the laser-etching SVGs (each layer's negative pattern and the outline cut).
    Export {
        /// The layout TOML.
        file: PathBuf,
        /// The output folder.
        #[arg(long)]
        out: PathBuf,
        /// Print what was written as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Reproduce the paper's Fig. 5: poke one cell, compare the naive mutual-capacitance
    /// scan with the combination readout, and write the figure as SVG.
    Ghosting {
        /// The layout TOML.
        file: PathBuf,
        /// The poked cell's index.
        #[arg(long, default_value_t = 40)]
        cell: usize,
        /// The poke's relative capacitance increase.
        #[arg(long, default_value_t = 0.3)]
        poke: f64,
        /// The SVG file.
        #[arg(long)]
        out: PathBuf,
        /// Print what was written as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// Reads and validates a layout file.
pub fn load(file: &Path) -> anyhow::Result<Layout> {
    let text = std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    Ok(Layout::from_toml(&text, &file.display().to_string())?)
}

#[derive(Serialize)]
struct CheckReport {
    name: String,
    cells: usize,
    top_strips: usize,
    bottom_strips: usize,
    groups: usize,
    rows_m1: usize,
    rows_m2: usize,
    steps: usize,
    rank: usize,
    condition: f64,
    condition_m1: f64,
    vertices: usize,
    triangles: usize,
    min_angle_deg: f64,
    min_angle_sheet_deg: f64,
    markers: usize,
    frame: [usize; 3],
    cell_strips: Vec<[usize; 2]>,
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Runs a `layout` subcommand.
pub fn run(cmd: LayoutCommand) -> anyhow::Result<()> {
    match cmd {
        LayoutCommand::Check { file, json } => {
            let layout = load(&file)?;
            let readout = Readout::for_layout(&layout);
            let solver = CellSolver::new(&readout)?;
            let solver_m1 = CellSolver::new(&readout.mandatory_only())?;
            let mesh = build_mesh(&layout, MeshParams::default())?;
            let report = CheckReport {
                name: layout.name.clone(),
                cells: layout.cells.len(),
                top_strips: layout.top.len(),
                bottom_strips: layout.bottom.len(),
                groups: layout.groups().len(),
                rows_m1: readout.rows_mandatory(),
                rows_m2: readout.rows_extra(),
                steps: readout.steps().len(),
                rank: solver.rank(),
                condition: solver.condition(),
                condition_m1: solver_m1.condition(),
                vertices: mesh.rest.len(),
                triangles: mesh.triangles.len(),
                min_angle_deg: mesh.min_angle_deg(),
                min_angle_sheet_deg: mesh.sheet_min_angle_deg(),
                markers: layout.markers.len(),
                frame: layout.frame,
                cell_strips: layout.cell_strips(),
            };
            if json {
                emit_json(&report)?;
            } else {
                println!("{}: ok — {}", file.display(), layout.description);
                println!(
                    "  strips {} top + {} bottom in {} group(s); {} cells; {} marker cells",
                    report.top_strips, report.bottom_strips, report.groups, report.cells, report.markers
                );
                println!(
                    "  readout: {} rows M^I + {} rows M^II in {} steps; rank {}; condition {:.2} (M^I alone {:.2})",
                    report.rows_m1, report.rows_m2, report.steps, report.rank, report.condition, report.condition_m1
                );
                println!(
                    "  mesh: {} vertices, {} triangles; smallest angle {:.1}° between cells, {:.1}° in the cell fans",
                    report.vertices, report.triangles, report.min_angle_sheet_deg, report.min_angle_deg
                );
            }
        }
        LayoutCommand::Mesh { file, out, max_edge, json } => {
            let layout = load(&file)?;
            let mesh = build_mesh(&layout, MeshParams { max_edge_mm: max_edge, ..MeshParams::default() })?;
            let text = match out.extension().and_then(|e| e.to_str()) {
                Some("obj") => write_obj(&mesh.rest, &mesh.triangles, Some(REST_MESH), None),
                Some("ply") => write_ply(&mesh.rest, &mesh.triangles, REST_MESH),
                _ => bail!("{}: the mesh format is chosen by extension: .obj or .ply", out.display()),
            };
            write(&out, &text)?;
            if json {
                let (vertices, triangles) = (mesh.rest.len(), mesh.triangles.len());
                return emit_json(&serde_json::json!({"wrote": out, "vertices": vertices, "triangles": triangles}));
            }
            println!("wrote {} ({} vertices, {} triangles)", out.display(), mesh.rest.len(), mesh.triangles.len());
        }
        LayoutCommand::Matrix { file, out, json } => {
            let layout = load(&file)?;
            let readout = Readout::for_layout(&layout);
            write(&out, &export::matrix_csv(&layout, &readout))?;
            if json {
                let (rows, cells) = (readout.rows.len(), readout.cells);
                return emit_json(&serde_json::json!({"wrote": out, "rows": rows, "cells": cells}));
            }
            println!("wrote {} ({} rows × {} cells)", out.display(), readout.rows.len(), readout.cells);
        }
        LayoutCommand::Export { file, out, json } => {
            let layout = load(&file)?;
            let readout = Readout::for_layout(&layout);
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let schedule = export::schedule(&layout, &readout);
            write(&out.join("schedule.csv"), &export::schedule_csv(&schedule))?;
            write(&out.join("schedule.json"), &export::schedule_json(&schedule))?;
            write(&out.join("etch-top.svg"), &export::etching_svg(&layout, Layer::Top))?;
            write(&out.join("etch-bottom.svg"), &export::etching_svg(&layout, Layer::Bottom))?;
            write(&out.join("outline-cut.svg"), &export::outline_svg(&layout))?;
            if json {
                let files = ["schedule.csv", "schedule.json", "etch-top.svg", "etch-bottom.svg", "outline-cut.svg"];
                let wrote: Vec<PathBuf> = files.iter().map(|f| out.join(f)).collect();
                return emit_json(&serde_json::json!({"wrote": wrote, "steps": readout.steps().len()}));
            }
            println!(
                "wrote schedule.csv, schedule.json ({} steps), etch-top.svg, etch-bottom.svg, outline-cut.svg to {}",
                readout.steps().len(),
                out.display()
            );
        }
        LayoutCommand::Ghosting { file, cell, poke, out, json } => {
            let layout = load(&file)?;
            if cell >= layout.cells.len() {
                bail!("--cell {cell}: the layout has {} cells", layout.cells.len());
            }
            let figure = ghosting_figure(&layout, cell, poke)?;
            write(&out, &figure.svg)?;
            if json {
                return emit_json(&serde_json::json!({
                    "wrote": out,
                    "cell": layout.cell_name(cell),
                    "poke_percent": poke * 100.0,
                    "ours_own_percent": figure.ours_own * 100.0,
                    "ours_elsewhere_max": figure.ours_spread,
                    "naive_own_percent": figure.naive_own * 100.0,
                    "naive_elsewhere_max_percent": figure.naive_spread * 100.0,
                    "naive_ghost_cells": figure.naive_ghosts,
                }));
            }
            println!(
                "poked {} by {:+.0} %: ours reads {:+.1} % there and at most {:.2e} elsewhere; the naive scan reads {:+.1} % there and up to {:+.1} % on {} other cells",
                layout.cell_name(cell),
                poke * 100.0,
                figure.ours_own * 100.0,
                figure.ours_spread,
                figure.naive_own * 100.0,
                figure.naive_spread * 100.0,
                figure.naive_ghosts
            );
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}

struct Ghosting {
    svg: String,
    ours_own: f64,
    ours_spread: f64,
    naive_own: f64,
    naive_spread: f64,
    naive_ghosts: usize,
}

fn ghosting_figure(layout: &Layout, cell: usize, poke: f64) -> anyhow::Result<Ghosting> {
    let readout = Readout::for_layout(layout);
    let solver = CellSolver::new(&readout)?;
    let rest: Vec<f64> =
        layout.cells.iter().map(|c| stretchcap_sensor::physics::plate_capacitance_pf(c.area_mm2, 2.8, 0.2)).collect();
    let mut poked = rest.clone();
    poked[cell] *= 1.0 + poke;
    let rel = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| b / a - 1.0).collect::<Vec<f64>>();
    let ours = rel(&solver.solve(&readout.measure(&rest))?, &solver.solve(&readout.measure(&poked))?);
    let naive = rel(&naive::naive_scan(layout, &rest)?, &naive::naive_scan(layout, &poked)?);
    let others = |v: &[f64]| v.iter().enumerate().filter(|(i, _)| *i != cell).map(|(_, x)| *x).collect::<Vec<f64>>();
    let spread = |v: &[f64]| others(v).iter().fold(0.0f64, |m, x| if x.abs() > m.abs() { *x } else { m });
    let svg = export::cells_figure(
        layout,
        &[
            ("true change (poked cell)", (0..layout.cells.len()).map(|i| if i == cell { poke } else { 0.0 }).collect()),
            ("naive mutual-capacitance scan", naive.clone()),
            ("combination readout (ours)", ours.clone()),
        ],
        poke,
    );
    Ok(Ghosting {
        svg,
        ours_own: ours[cell],
        ours_spread: spread(&ours).abs(),
        naive_own: naive[cell],
        naive_spread: spread(&naive),
        naive_ghosts: others(&naive).iter().filter(|x| x.abs() > 0.005).count(),
    })
}
