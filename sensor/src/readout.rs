//! The time-multiplexed readout: measurement combinations and the matrix `M`.
//!
//! In one measurement a set of *source* strips (from both layers) is driven and every other
//! strip is grounded. A cell is measured iff exactly one of its two strips is a source: its
//! capacitor then spans the source/ground cut, and the capacitances of all such cells add up.
//! A row of `M` therefore has a 1 exactly for those cells.
//!
//! Rows, per sub-sensor group, are chosen in this order:
//! * `M^I` (mandatory): one top and one bottom strip as the source. The pairs that form a cell
//!   come first, then the other pairs, then single strips. Rows are taken greedily while they
//!   are linearly independent of those already taken, until there are as many as cells (the
//!   paper's construction; the greedy check makes it hold for any layout).
//! * `M^II` (extra): every remaining candidate, i.e. the other top/bottom pairs and each
//!   single strip as the source. Duplicate and empty rows are dropped. They cost no extra
//!   switching hardware, and each one adds an independently noisy observation of the cells
//!   on its strips, so the least-squares solve averages the noise down (see
//!   `docs/sensor-model.md`). The paper also measured "all remaining combinations".
//!
//! Groups (sub-sensors) are read in parallel: schedule step `k` measures row `k` of every group.

/// Whether a row is mandatory or extra.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// A row of `M^I`.
    Mandatory,
    /// A row of `M^II`.
    Extra,
}

/// One measurement combination.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReadoutRow {
    /// The sub-sensor it reads.
    pub group: u32,
    /// Top strips driven as the source.
    pub source_top: Vec<usize>,
    /// Bottom strips driven as the source.
    pub source_bottom: Vec<usize>,
    /// `M^I` or `M^II`.
    pub part: Part,
    /// The cells it measures (their capacitances add up), ascending.
    pub cells: Vec<usize>,
}

/// The readout of a layout: all rows, mandatory rows first within each group.
#[derive(Clone, Debug, PartialEq)]
pub struct Readout {
    /// The rows, grouped by sub-sensor, `M^I` before `M^II` in each.
    pub rows: Vec<ReadoutRow>,
    /// Number of cells (columns of `M`).
    pub cells: usize,
}

/// Gram–Schmidt basis used to test rows for linear independence.
struct Basis {
    vectors: Vec<Vec<f64>>,
}

impl Basis {
    /// Adds `v` if it is independent of the basis; returns whether it was.
    fn try_add(&mut self, v: &[f64]) -> bool {
        let mut r = v.to_vec();
        for _ in 0..2 {
            for b in &self.vectors {
                let d: f64 = r.iter().zip(b).map(|(x, y)| x * y).sum();
                r.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
            }
        }
        let norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm < 1e-9 {
            return false;
        }
        r.iter_mut().for_each(|x| *x /= norm);
        self.vectors.push(r);
        true
    }
}

impl Readout {
    /// The readout (`M^I` and `M^II`) of a layout.
    pub fn for_layout(layout: &crate::Layout) -> Readout {
        let cell_strips = layout.cell_strips();
        let n = cell_strips.len();
        let mut rows = Vec::new();
        for group in layout.groups() {
            let tops: Vec<usize> = (0..layout.top.len()).filter(|&i| layout.top[i].group == group).collect();
            let bottoms: Vec<usize> = (0..layout.bottom.len()).filter(|&i| layout.bottom[i].group == group).collect();
            let group_cells = layout.cells.iter().filter(|c| c.group == group).count();
            let is_cell = |t: usize, b: usize| cell_strips.iter().any(|c| c[0] == t && c[1] == b);
            let mut candidates: Vec<(Vec<usize>, Vec<usize>)> = Vec::new();
            candidates.extend(layout.cells.iter().filter(|c| c.group == group).map(|c| (vec![c.top], vec![c.bottom])));
            for &b in &bottoms {
                for &t in &tops {
                    if !is_cell(t, b) {
                        candidates.push((vec![t], vec![b]));
                    }
                }
            }
            candidates.extend(tops.iter().map(|&t| (vec![t], vec![])));
            candidates.extend(bottoms.iter().map(|&b| (vec![], vec![b])));

            let mut basis = Basis { vectors: Vec::new() };
            let mut seen: Vec<Vec<usize>> = Vec::new();
            let mut mandatory = Vec::new();
            let mut extra = Vec::new();
            for (st, sb) in candidates {
                let cells = measured_cells(&cell_strips, &st, &sb);
                if cells.is_empty() || seen.contains(&cells) {
                    continue;
                }
                seen.push(cells.clone());
                let mut v = vec![0.0; n];
                cells.iter().for_each(|&c| v[c] = 1.0);
                let row = ReadoutRow { group, source_top: st, source_bottom: sb, part: Part::Extra, cells };
                if mandatory.len() < group_cells && basis.try_add(&v) {
                    mandatory.push(ReadoutRow { part: Part::Mandatory, ..row });
                } else {
                    extra.push(row);
                }
            }
            rows.extend(mandatory);
            rows.extend(extra);
        }
        Readout { rows, cells: n }
    }

    /// Only the mandatory rows (`M^I`).
    pub fn mandatory_only(&self) -> Readout {
        Readout { rows: self.rows.iter().filter(|r| r.part == Part::Mandatory).cloned().collect(), cells: self.cells }
    }

    /// Number of `M^I` rows.
    pub fn rows_mandatory(&self) -> usize {
        self.rows.iter().filter(|r| r.part == Part::Mandatory).count()
    }

    /// Number of `M^II` rows.
    pub fn rows_extra(&self) -> usize {
        self.rows.len() - self.rows_mandatory()
    }

    /// `M` as dense rows of 0/1.
    pub fn matrix(&self) -> Vec<Vec<f64>> {
        self.rows
            .iter()
            .map(|r| {
                let mut v = vec![0.0; self.cells];
                r.cells.iter().for_each(|&c| v[c] = 1.0);
                v
            })
            .collect()
    }

    /// What each combination measures for cell capacitances `cells`: `M · C_cells`.
    pub fn measure(&self, cells: &[f64]) -> Vec<f64> {
        self.rows.iter().map(|r| r.cells.iter().map(|&c| cells[c]).sum()).collect()
    }

    /// The switching schedule: step `k` lists, for every group, the row it measures then.
    pub fn steps(&self) -> Vec<Vec<usize>> {
        let mut groups: Vec<u32> = self.rows.iter().map(|r| r.group).collect();
        groups.dedup();
        let per_group: Vec<Vec<usize>> =
            groups.iter().map(|g| (0..self.rows.len()).filter(|&i| self.rows[i].group == *g).collect()).collect();
        let steps = per_group.iter().map(Vec::len).max().unwrap_or(0);
        (0..steps).map(|k| per_group.iter().filter_map(|rows| rows.get(k).copied()).collect()).collect()
    }
}

/// The cells whose capacitor spans the cut between `source_top ∪ source_bottom` and the rest.
pub fn measured_cells(cell_strips: &[[usize; 2]], source_top: &[usize], source_bottom: &[usize]) -> Vec<usize> {
    (0..cell_strips.len())
        .filter(|&c| source_top.contains(&cell_strips[c][0]) != source_bottom.contains(&cell_strips[c][1]))
        .collect()
}
