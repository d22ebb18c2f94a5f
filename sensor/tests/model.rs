//! The sensor model against known answers, on every shipped layout.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)] // test code

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stretchcap_sensor::generate::{self, sheet_distance};
use stretchcap_sensor::naive::naive_scan;
use stretchcap_sensor::{CellSolver, Layout, LayoutError, LayoutSpec, Part, Readout, ShapeSpec};

fn layout(spec: LayoutSpec) -> Layout {
    Layout::from_spec(spec, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn shipped() -> Vec<Layout> {
    generate::shipped().into_iter().map(|(_, s)| layout(s)).collect()
}

fn random_cells(n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(5.0..50.0)).collect()
}

#[test]
fn shipped_layouts_have_the_documented_counts() {
    let counts: Vec<_> =
        shipped().iter().map(|l| (l.top.len(), l.bottom.len(), l.cells.len(), l.markers.len())).collect();
    assert_eq!(counts, vec![(2, 3, 6, 6), (12, 12, 92, 21), (24, 24, 144, 30)]);
    let biceps = &shipped()[2];
    assert_eq!(biceps.groups(), vec![0, 1, 2, 3]);
    for g in 0..4 {
        assert_eq!(biceps.cells.iter().filter(|c| c.group == g).count(), 36);
    }
}

#[test]
fn prototype_cells_are_discs_and_markers_at_most_50_mm_apart() {
    let l = &shipped()[1];
    let disc = std::f64::consts::PI * 16.0;
    for c in &l.cells {
        assert!((c.area_mm2 - disc).abs() / disc < 0.01, "cell area {} vs disc {disc}", c.area_mm2);
    }
    let circ = l.topology.circumference();
    assert_eq!(circ, Some(250.0));
    for &m in &l.markers {
        let nearest = l
            .markers
            .iter()
            .filter(|&&o| o != m)
            .map(|&o| sheet_distance(l.cells[m].centroid, l.cells[o].centroid, circ))
            .fold(f64::INFINITY, f64::min);
        assert!(nearest <= 50.0, "marker {} is {nearest:.1} mm from its nearest neighbour", l.cell_name(m));
    }
}

#[test]
fn paper_example_row_matches_fig_6() {
    let l = &shipped()[0];
    let readout = Readout::for_layout(l);
    // Cell order is the paper's: 1A, 2A, 1B, 2B, 1Γ, 2Γ.
    let names: Vec<_> = (0..6).map(|c| l.cell_name(c)).collect();
    assert_eq!(names, ["1×A", "2×A", "1×B", "2×B", "1×Γ", "2×Γ"]);
    // Source {1, Γ}, ground {2, A, B}: C_1A + C_1B + C_2Γ.
    let row = readout.rows.iter().find(|r| r.source_top == [0] && r.source_bottom == [2]).unwrap();
    assert_eq!(row.cells, vec![0, 2, 5]);
    assert_eq!(readout.rows_mandatory(), 6);
}

#[test]
fn noiseless_rounds_recover_cells_to_1e_9_relative() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for l in shipped() {
        let readout = Readout::for_layout(&l);
        for r in [readout.clone(), readout.mandatory_only()] {
            let solver = CellSolver::new(&r).unwrap_or_else(|e| panic!("{}: {e}", l.name));
            assert_eq!(solver.rank(), l.cells.len());
            for _ in 0..5 {
                let truth = random_cells(l.cells.len(), &mut rng);
                let got = solver.solve(&r.measure(&truth)).unwrap();
                for (g, t) in got.iter().zip(&truth) {
                    assert!((g - t).abs() <= 1e-9 * t, "{}: {g} vs {t}", l.name);
                }
            }
        }
    }
}

#[test]
fn extra_rows_lower_the_rms_error_under_noise() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let sigma = 0.5; // pF per measurement
    for l in shipped() {
        let full = Readout::for_layout(&l);
        let mandatory = full.mandatory_only();
        let mut rms = [0.0, 0.0];
        for (k, r) in [&mandatory, &full].into_iter().enumerate() {
            let solver = CellSolver::new(r).unwrap();
            let mut sum = 0.0;
            let trials = 200;
            for _ in 0..trials {
                let truth = random_cells(l.cells.len(), &mut rng);
                let noisy: Vec<f64> = r.measure(&truth).iter().map(|m| m + sigma * gaussian(&mut rng)).collect();
                let got = solver.solve(&noisy).unwrap();
                sum += got.iter().zip(&truth).map(|(g, t)| (g - t).powi(2)).sum::<f64>();
            }
            rms[k] = (sum / (trials * l.cells.len()) as f64).sqrt();
        }
        assert!(rms[1] < rms[0], "{}: M^I+M^II rms {} not below M^I rms {}", l.name, rms[1], rms[0]);
    }
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(rand_distr::StandardNormal)
}

#[test]
fn missing_rows_are_solved_from_the_rows_present() {
    let l = &shipped()[1];
    let readout = Readout::for_layout(l);
    let mut solver = CellSolver::new(&readout).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let truth = random_cells(l.cells.len(), &mut rng);
    let mut measured = readout.measure(&truth);
    // Drop one mandatory and two extra rows; the extras make up for it.
    let first_extra = readout.rows.iter().position(|r| r.part == Part::Extra).unwrap();
    let missing = [4, first_extra, first_extra + 5];
    for &m in &missing {
        measured[m] = f64::NAN;
    }
    for _ in 0..2 {
        let got = solver.solve_with_missing(&measured, &missing).unwrap();
        for (g, t) in got.iter().zip(&truth) {
            assert!((g - t).abs() <= 1e-9 * t);
        }
    }
    // Without M^II, a missing mandatory row leaves the system underdetermined.
    let mut mandatory = CellSolver::new(&readout.mandatory_only()).unwrap();
    let m1 = readout.mandatory_only().measure(&truth);
    assert!(mandatory.solve_with_missing(&m1, &[0]).is_err());
}

#[test]
fn naive_scan_ghosts_where_our_scheme_localizes() {
    let l = &shipped()[1];
    let readout = Readout::for_layout(l);
    let solver = CellSolver::new(&readout).unwrap();
    let rest: Vec<f64> = l.cells.iter().map(|c| c.area_mm2 * 0.05).collect();
    let poked_cell = 40;
    let mut poked = rest.clone();
    poked[poked_cell] *= 1.3;
    let ours_rest = solver.solve(&readout.measure(&rest)).unwrap();
    let ours = solver.solve(&readout.measure(&poked)).unwrap();
    let naive_rest = naive_scan(l, &rest).unwrap();
    let naive = naive_scan(l, &poked).unwrap();
    let change = |a: &[f64], b: &[f64], i: usize| b[i] / a[i] - 1.0;
    // Ours: the poked cell changes by exactly 30 %, no other cell moves.
    assert!((change(&ours_rest, &ours, poked_cell) - 0.3).abs() < 1e-9);
    let ours_spread =
        (0..l.cells.len()).filter(|&i| i != poked_cell).map(|i| change(&ours_rest, &ours, i).abs()).fold(0.0, f64::max);
    assert!(ours_spread < 1e-9);
    // Naive: the poked cell's change is underestimated and others ghost.
    let naive_own = change(&naive_rest, &naive, poked_cell);
    assert!(naive_own < 0.3 && naive_own > 0.0, "{naive_own}");
    let ghosts =
        (0..l.cells.len()).filter(|&i| i != poked_cell && change(&naive_rest, &naive, i).abs() > 0.005).count();
    assert!(ghosts >= 3, "naive scan spread the poke to only {ghosts} other cells");
}

fn with_spec(edit: impl FnOnce(&mut LayoutSpec)) -> Result<Layout, LayoutError> {
    let mut spec = generate::paper_3x2();
    edit(&mut spec);
    Layout::from_spec(spec, "bad.toml")
}

#[test]
fn bad_layouts_are_rejected_with_clear_errors() {
    let open = with_spec(|s| {
        s.outline.points.pop();
    });
    assert!(matches!(open, Err(LayoutError::Outline { .. })), "{open:?}");
    assert!(open.unwrap_err().to_string().contains("open"));

    let overlap = with_spec(|s| s.top[1].shapes = s.top[0].shapes.clone());
    let msg = overlap.unwrap_err().to_string();
    assert!(msg.contains("top strips `1` and `2` overlap"), "{msg}");

    let twice = with_spec(|s| {
        s.bottom[0].shapes = vec![
            ShapeSpec::Polygon { polygon: vec![[8.0, 10.0], [26.0, 10.0], [26.0, 20.0], [8.0, 20.0]] },
            ShapeSpec::Polygon { polygon: vec![[8.0, 22.0], [26.0, 22.0], [26.0, 24.0], [8.0, 24.0]] },
        ]
    });
    let msg = twice.unwrap_err().to_string();
    assert!(msg.contains("`1` (top) and `A` (bottom) cross 2 times"), "{msg}");

    let missing = with_spec(|s| s.markers.cells.push(["1".into(), "Z".into()]));
    let msg = missing.unwrap_err().to_string();
    assert!(msg.contains("[1, Z]") && msg.contains("unknown strip"), "{msg}");
}

#[test]
fn layout_files_parse_with_positions_in_errors() {
    let text = "name = \"x\"\n[outline]\npoints = [[0, 0], [1, 0]]\nbogus = 1\n";
    match Layout::from_toml(text, "x.toml") {
        Err(LayoutError::Parse { file, line, .. }) => assert_eq!((file.as_str(), line), ("x.toml", 4)),
        other => panic!("{other:?}"),
    }
}

/// Found by the `layout` fuzz target after 9.1 M executions (docs/fuzzing.md): a polygon
/// coordinate of 2.3e167 mm made the polygon union (geo over i_overlay) panic, "Invalid
/// adapter bounds: CoordinatesOutOfRange". Now an error naming the file and the strip.
#[test]
fn a_coordinate_out_of_any_sensors_range_is_an_error_naming_the_strip() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz-layout-coordinate-2e167.toml");
    let text = String::from_utf8_lossy(&std::fs::read(path).unwrap()).into_owned();
    let e = stretchcap_sensor::Layout::from_toml(&text, "fuzzed.toml").unwrap_err().to_string();
    assert!(e.contains("fuzzed.toml") && e.contains("strip `1`") && e.contains("coordinate"), "{e}");
    // The bound is far from any sensor: the shipped layouts still load.
    for name in ["paper-3x2", "prototype-92", "biceps-144"] {
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../config/sensors/{name}.toml"));
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(stretchcap_sensor::Layout::from_toml(&text, name).is_ok(), "{name}");
    }
}
