//! The paper's Table 1 (test MSE) and Table 2 (normalised distance of rollouts), from the
//! files the stages wrote: each cell the mean and the sample standard deviation over training
//! seeds of one method on one task. Every figure is recomputed from the rows
//! (`predictions.csv`: the normalised true and predicted actions; `rollouts.csv`: the
//! normalised distances), never copied from a score file, so a table is only as good as the
//! predictions it names. The paper's real-robot figures stand beside the simulated ones as
//! rows of their own, labelled as such, never mixed into a cell.

use super::EvalError;
use crate::train::run::predictions;
use aurl_gym::TaskId;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The tasks the paper reports, in its column order: a fact of the paper, so a task added
/// here has no paper column.
pub const PAPER_TASKS: [TaskId; 5] = [
    TaskId::Rattling,
    TaskId::Shaking,
    TaskId::Swatting,
    TaskId::StrikingHorizontal,
    TaskId::StrikingVertical,
];

/// The tables' row labels: the paper's names of its methods, and of the rows beside them. The
/// one spelling of each, which the paper's figures, the protocol's rows and the report's
/// findings all use.
pub mod label {
    pub const RANDOM: &str = "Random";
    pub const ORACLE: &str = "Oracle";
    pub const SUP: &str = "Sup";
    pub const SUP_AUG: &str = "Sup+Aug";
    pub const PRETRAINED_AUDIO: &str = "Pre. audio";
    pub const PRETRAINED_VIDEO: &str = "Pre. video";
    pub const AURL: &str = "AuRL";
    pub const AURL_ACT: &str = "AuRL+Act";
    pub const AURL_AA: &str = "AuRL+AA";
    pub const AURL_ALL: &str = "AuRL+All";
    /// The search's rows, marked as not the paper's.
    pub const SEARCH: &str = "Search (sim. only)";
    /// Table 2's check of its scale: each recording's own action rolled out again.
    pub const TRUTH: &str = "Truth (a repeat)";

    /// The row of a method beyond the paper's (`method` is its own label, "SimSiam").
    pub fn beyond(method: &str) -> String {
        format!("{method} (beyond the paper)")
    }
}

/// One paper figure per task of [`PAPER_TASKS`], in its order.
type PerTask = [f64; PAPER_TASKS.len()];

/// The paper's Table 1 on the real robot (MSE, normalised units), per method.
pub const PAPER_TABLE_1: [(&str, PerTask); 10] = [
    (label::RANDOM, [2.36, 2.61, 0.67, 1.10, 1.06]),
    (label::ORACLE, [0.07, 0.07, 0.06, 0.31, 0.32]),
    (label::SUP, [0.25, 0.28, 0.09, 0.59, 0.45]),
    (label::SUP_AUG, [2.37, 2.19, 0.27, 0.76, 0.58]),
    (label::PRETRAINED_AUDIO, [3.10, 4.19, 0.25, 0.65, 0.53]),
    (label::PRETRAINED_VIDEO, [2.30, 3.05, 0.05, 0.52, 0.48]),
    (label::AURL, [0.12, 0.22, 0.02, 0.53, 0.39]),
    (label::AURL_ACT, [0.12, 0.23, 0.02, 0.58, 0.41]),
    (label::AURL_AA, [0.14, 0.26, 0.01, 0.54, 0.38]),
    (label::AURL_ALL, [0.12, 0.15, 0.01, 0.60, 0.43]),
];

/// The paper's Table 2 on the real robot (normalised DTW of rollouts).
pub const PAPER_TABLE_2: [(&str, PerTask); 6] = [
    (label::RANDOM, [4.95, 8.33, 7.12, 6.05, 3.36]),
    (label::ORACLE, [1.07, 7.61, 4.47, 3.24, 1.85]),
    (label::SUP, [1.10, 7.67, 5.86, 2.43, 2.53]),
    (label::SUP_AUG, [6.51, 8.22, 5.80, 3.81, 2.37]),
    (label::AURL, [0.96, 7.76, 5.23, 2.35, 2.05]),
    (label::AURL_AA, [0.97, 7.68, 4.98, 2.18, 2.13]),
];

/// The paper's figure for `method` (a [`label`]) on `task` in `table`; `None` where the paper
/// has no such row or column.
pub fn paper_figure(table: &[(&str, PerTask)], method: &str, task: TaskId) -> Option<f64> {
    let column = PAPER_TASKS.iter().position(|&t| t == task)?;
    table
        .iter()
        .find(|(m, _)| *m == method)
        .map(|(_, row)| row[column])
}

/// One method's figure on one task at one seed, and the file it comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    pub task: String,
    /// The row's label (the paper's: `AuRL`, `Sup+Aug`, ...).
    pub method: String,
    pub seed: u64,
    /// `predictions.csv` (Table 1) or `rollouts.csv` (Table 2).
    pub file: PathBuf,
    /// Table 2: the method's name inside `rollouts.csv`.
    #[serde(default)]
    pub rollout_method: Option<String>,
}

/// A cell: the mean over seeds, their sample standard deviation (none for one seed), and the
/// seeds' own figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub mean: f64,
    pub std: Option<f64>,
    pub per_seed: Vec<(u64, f64)>,
}

impl Cell {
    fn of(per_seed: Vec<(u64, f64)>) -> Self {
        let n = per_seed.len() as f64;
        let mean = per_seed.iter().map(|(_, v)| v).sum::<f64>() / n;
        let std = (per_seed.len() > 1).then(|| {
            (per_seed
                .iter()
                .map(|(_, v)| (v - mean).powi(2))
                .sum::<f64>()
                / (n - 1.0))
                .sqrt()
        });
        Cell {
            mean,
            std,
            per_seed,
        }
    }
}

/// A table: rows by method (in the order first given), columns by task (the paper's order,
/// then any other).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table {
    pub title: String,
    pub methods: Vec<String>,
    pub tasks: Vec<String>,
    pub cells: BTreeMap<String, BTreeMap<String, Cell>>,
    /// The paper's real-robot rows, for the same tasks.
    pub paper: Vec<(String, Vec<Option<f64>>)>,
}

/// Table 1 from each entry's `predictions.csv`: per seed, the squared error of the normalised
/// actions summed over dimensions and averaged over the test episodes.
pub fn table_1(entries: &[Entry]) -> Result<Table, EvalError> {
    let figure = |e: &Entry| -> Result<f64, EvalError> {
        let p = predictions::read(&e.file)?;
        if p.rows.is_empty() {
            return Err(EvalError::Config(format!(
                "{}: no test rows",
                e.file.display()
            )));
        }
        let total: f64 = p
            .rows
            .iter()
            .map(|r| {
                r.truth_normalised
                    .iter()
                    .zip(&r.predicted_normalised)
                    .map(|(t, q)| (t - q).powi(2))
                    .sum::<f64>()
            })
            .sum();
        Ok(total / p.rows.len() as f64)
    };
    build(
        "Table 1: test MSE (normalised units; lower is better)",
        entries,
        figure,
        &PAPER_TABLE_1,
    )
}

/// Table 2 from each entry's `rollouts.csv`: per seed, the mean normalised distance of the
/// method's rollouts.
pub fn table_2(entries: &[Entry]) -> Result<Table, EvalError> {
    let figure = |e: &Entry| -> Result<f64, EvalError> {
        let name = e.rollout_method.as_deref().unwrap_or(&e.method);
        let values = rollout_distances(&e.file, name)?;
        if values.is_empty() {
            return Err(EvalError::Config(format!(
                "{}: no rollouts of {name}",
                e.file.display()
            )));
        }
        Ok(values.iter().sum::<f64>() / values.len() as f64)
    };
    build(
        "Table 2: normalised distance of rollouts to the desired sound (0: a repeat's; lower is better)",
        entries,
        figure,
        &PAPER_TABLE_2,
    )
}

/// The normalised distances of `method`'s rows of a `rollouts.csv`.
pub fn rollout_distances(path: &Path, method: &str) -> Result<Vec<f64>, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |detail: String| EvalError::Config(format!("{}: {detail}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| bad("empty".into()))?
        .split(',')
        .collect();
    let column = header
        .iter()
        .position(|h| *h == "normalised")
        .filter(|_| header.first() == Some(&"method"))
        .ok_or_else(|| bad("not a rollouts file (no method and normalised columns)".into()))?;
    let mut values = Vec::new();
    for (k, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            return Err(bad(format!("line {}: {} cells", k + 2, cells.len())));
        }
        if cells[0] == method {
            let v: f64 = cells[column]
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| bad(format!("line {}: {:?}", k + 2, cells[column])))?;
            values.push(v);
        }
    }
    Ok(values)
}

fn build(
    title: &str,
    entries: &[Entry],
    figure: impl Fn(&Entry) -> Result<f64, EvalError>,
    paper: &[(&str, PerTask)],
) -> Result<Table, EvalError> {
    let mut methods: Vec<String> = Vec::new();
    let mut tasks: Vec<String> = Vec::new();
    let mut seeds: BTreeMap<(String, String), Vec<(u64, f64)>> = BTreeMap::new();
    for e in entries {
        if !methods.contains(&e.method) {
            methods.push(e.method.clone());
        }
        if !tasks.contains(&e.task) {
            tasks.push(e.task.clone());
        }
        let list = seeds.entry((e.method.clone(), e.task.clone())).or_default();
        if list.iter().any(|(s, _)| *s == e.seed) {
            return Err(EvalError::Config(format!(
                "{} on {} at seed {} is given twice",
                e.method, e.task, e.seed
            )));
        }
        list.push((e.seed, figure(e)?));
    }
    // The tasks in `TaskId::ALL`'s order; a name that is none of them last.
    let order = |t: &String| {
        TaskId::ALL
            .iter()
            .position(|p| p.name() == t)
            .unwrap_or(TaskId::ALL.len())
    };
    let column = |t: &str| PAPER_TASKS.iter().position(|p| p.name() == t);
    tasks.sort_by_key(order);
    let mut cells: BTreeMap<String, BTreeMap<String, Cell>> = BTreeMap::new();
    for ((method, task), list) in seeds {
        cells
            .entry(method)
            .or_default()
            .insert(task, Cell::of(list));
    }
    let paper = paper
        .iter()
        .map(|(m, row)| {
            let values = tasks.iter().map(|t| column(t).map(|i| row[i])).collect();
            (m.to_string(), values)
        })
        .collect();
    Ok(Table {
        title: title.to_string(),
        methods,
        tasks,
        cells,
        paper,
    })
}

impl Table {
    /// Long form, one row per figure: `source,method,task,mean,std,seeds`, the paper's rows
    /// with source `paper (real robot)`.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("source,method,task,mean,std,seeds\n");
        for m in &self.methods {
            for t in &self.tasks {
                if let Some(c) = self.cells.get(m).and_then(|r| r.get(t)) {
                    let std = c.std.map(|s| s.to_string()).unwrap_or_default();
                    let _ = writeln!(
                        out,
                        "simulation,{m},{t},{},{std},{}",
                        c.mean,
                        c.per_seed.len()
                    );
                }
            }
        }
        for (m, row) in &self.paper {
            for (t, v) in self.tasks.iter().zip(row) {
                if let Some(v) = v {
                    let _ = writeln!(out, "paper (real robot),{m},{t},{v},,");
                }
            }
        }
        out
    }

    /// One row per method for `task`: its simulated cell (where it ran) beside the paper's
    /// figure (where the paper has one). The paper's methods come in its order, then those
    /// beyond it (the search, the truth, other methods) in this table's.
    pub fn side_by_side(&self, task: &str) -> Vec<(&str, Option<&Cell>, Option<f64>)> {
        let column = self.tasks.iter().position(|t| t == task);
        let paper = |m: &str| {
            self.paper
                .iter()
                .find(|(p, _)| p == m)
                .and_then(|(_, row)| column.and_then(|c| row[c]))
        };
        let simulated = |m: &str| self.cells.get(m).and_then(|r| r.get(task));
        let mut names: Vec<&str> = self.paper.iter().map(|(m, _)| m.as_str()).collect();
        names.extend(
            self.methods
                .iter()
                .map(String::as_str)
                .filter(|m| !self.paper.iter().any(|(p, _)| p == m)),
        );
        names
            .into_iter()
            .map(|m| (m, simulated(m), paper(m)))
            .filter(|(_, sim, paper)| sim.is_some() || paper.is_some())
            .collect()
    }

    /// Per task, one Markdown table: each method's simulated figure (mean ± std over seeds,
    /// the seeds in brackets) beside the paper's real-robot figure.
    pub fn to_markdown(&self) -> String {
        let mut out = format!(
            "### {}\n\nSimulation: mean ± std over seeds (seeds in brackets), three significant figures. The paper: its real-robot figure, beside it but not comparable cell by cell.\n",
            self.title
        );
        for task in &self.tasks {
            let _ = write!(
                out,
                "\n#### {task}\n\n| method | simulation | the paper (real robot) |\n|---|---|---|\n"
            );
            for (m, sim, paper) in self.side_by_side(task) {
                let _ = writeln!(
                    out,
                    "| {m} | {} | {} |",
                    sim.map_or("–".into(), Cell::shown),
                    paper.map_or("–".into(), |v| format!("{v:.2}"))
                );
            }
        }
        out
    }
}

impl Cell {
    /// The cell as a table shows it: the mean (± the standard deviation) to three significant
    /// figures, and the number of seeds.
    pub fn shown(&self) -> String {
        match self.std {
            Some(s) => format!(
                "{} ± {} ({})",
                sig3(self.mean),
                sig3(s),
                self.per_seed.len()
            ),
            None => format!("{} (1)", sig3(self.mean)),
        }
    }
}

/// `x` to three significant figures, as a table or a figure's caption gives a number (never a
/// float's sixteen digits).
pub fn sig3(x: f64) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    if x == 0.0 {
        return "0".into();
    }
    // Rounded first, so that 0.9996 is "1.00", not "1.000".
    let rounded: f64 = format!("{x:.2e}").parse().expect("a float's own format");
    let digits = (2 - rounded.abs().log10().floor() as i32).max(0) as usize;
    format!("{rounded:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::run::predictions::{PredictionRow, Predictions};

    #[test]
    fn numbers_are_given_to_three_significant_figures() {
        for (x, shown) in [
            (0.9036336246745972, "0.904"),
            (12.3456, "12.3"),
            (0.000123456, "0.000123"),
            (1234.5, "1230"),
            (-0.5, "-0.500"),
            (0.9996, "1.00"),
            (0.0, "0"),
            (f64::NAN, "NaN"),
        ] {
            assert_eq!(sig3(x), shown, "{x}");
        }
    }

    #[test]
    fn a_paper_figure_by_row_and_task() {
        let random = |t| paper_figure(&PAPER_TABLE_2, label::RANDOM, t);
        assert_eq!(random(TaskId::Rattling), Some(4.95));
        assert_eq!(random(TaskId::StrikingVertical), Some(3.36));
        assert_eq!(
            paper_figure(&PAPER_TABLE_2, label::SEARCH, TaskId::Rattling),
            None
        );
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("aurl-tables-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    fn predictions(path: &Path, pairs: &[(f64, f64)]) {
        let rows = pairs
            .iter()
            .enumerate()
            .map(|(k, &(t, p))| PredictionRow {
                episode: k,
                action_id: k,
                repeat: 0,
                truth: vec![t],
                predicted: vec![p],
                truth_normalised: vec![t],
                predicted_normalised: vec![p],
                // Deliberately wrong: the table recomputes from the actions.
                squared_error: 99.0,
            })
            .collect();
        let p = Predictions {
            names: vec!["v".into()],
            rows,
        };
        std::fs::write(path, p.to_csv()).unwrap();
    }

    #[test]
    fn cells_are_the_mean_and_sample_spread_over_seeds_of_the_recomputed_errors() {
        // Seed 0: errors 0 and 1 -> 0.5. Seed 1: 0.25 and 0.25 -> 0.25.
        let (a, b) = (scratch("a.csv"), scratch("b.csv"));
        predictions(&a, &[(0.0, 0.0), (1.0, 0.0)]);
        predictions(&b, &[(0.5, 0.0), (0.0, 0.5)]);
        let entry = |seed, file: &Path, task: &str| Entry {
            task: task.into(),
            method: "AuRL".into(),
            seed,
            file: file.to_path_buf(),
            rollout_method: None,
        };
        let t = table_1(&[
            entry(0, &a, "shaking"),
            entry(1, &b, "shaking"),
            entry(0, &a, "rattling"),
        ])
        .unwrap();
        // The paper's column order, whatever the entries' order.
        assert_eq!(t.tasks, ["rattling", "shaking"]);
        let c = &t.cells["AuRL"]["shaking"];
        assert!((c.mean - 0.375).abs() < 1e-12);
        assert!((c.std.unwrap() - (2.0f64 * 0.125f64.powi(2)).sqrt()).abs() < 1e-12);
        assert_eq!(t.cells["AuRL"]["rattling"].std, None);
        // The paper's rows for the same columns, apart.
        assert_eq!(
            t.paper[6],
            ("AuRL".to_string(), vec![Some(0.12), Some(0.22)])
        );
        // Each task's table: the simulated figure beside the paper's, the paper's rows in its
        // order (with its Pre. audio, which did not run here).
        let md = t.to_markdown();
        assert!(md.contains("| AuRL | 0.500 (1) | 0.12 |"), "{md}");
        assert!(md.contains("| AuRL | 0.375 ± 0.177 (2) | 0.22 |"), "{md}");
        assert!(md.contains("| Pre. audio | – | 4.19 |"), "{md}");
        let rows = t.side_by_side("shaking");
        assert_eq!(rows[0].0, label::RANDOM);
        assert_eq!(rows.len(), PAPER_TABLE_1.len());
        let csv = t.to_csv();
        assert!(csv.contains("simulation,AuRL,shaking,0.375,"), "{csv}");
        assert!(
            csv.contains("paper (real robot),AuRL,shaking,0.22,,"),
            "{csv}"
        );
        // A seed given twice is refused.
        let e = table_1(&[entry(0, &a, "shaking"), entry(0, &b, "shaking")]).unwrap_err();
        assert!(e.to_string().contains("given twice"), "{e}");
    }

    #[test]
    fn table_2_averages_one_method_s_normalised_distances() {
        let path = scratch("rollouts.csv");
        std::fs::write(
            &path,
            "method,episode,action_id,repeat,action_v,seed,distance,normalised\n\
             probe,0,0,0,1,7,0.3,1.5\nprobe,1,0,1,1,7,0.2,0.5\ntruth,0,0,0,1,7,0.1,-0.5\n",
        )
        .unwrap();
        let t = table_2(&[Entry {
            task: "shaking".into(),
            method: "AuRL".into(),
            seed: 0,
            file: path.clone(),
            rollout_method: Some("probe".into()),
        }])
        .unwrap();
        assert!((t.cells["AuRL"]["shaking"].mean - 1.0).abs() < 1e-12);
        assert_eq!(rollout_distances(&path, "truth").unwrap(), vec![-0.5]);
        std::fs::write(&path, "a,b\n").unwrap();
        assert!(rollout_distances(&path, "probe").is_err());
    }
}
