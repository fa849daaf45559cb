//! `predictions.csv`, the test split's predictions of one method: one row per test episode
//! (`episode,action_id,repeat`), then the true and the predicted action in task units, both
//! again in the train split's normalised units, and the row's squared error. Plain numbers
//! and a header, so that pandas reads it as it is; the evaluation writes it, the rollouts and
//! the tables read it back through [`read`]. Written and read by hand rather than through a
//! CSV crate: every field is a number or one of the task's action names (identifiers), so
//! nothing needs quoting, and the reader checks the one layout there is.

use super::{RunError, io};
use std::fmt::Write as _;
use std::path::Path;

/// One test episode's row.
#[derive(Clone, Debug, PartialEq)]
pub struct PredictionRow {
    pub episode: usize,
    pub action_id: usize,
    pub repeat: usize,
    /// The recorded action, task units.
    pub truth: Vec<f64>,
    /// The method's action as executed (clamped and rounded into the task's space).
    pub predicted: Vec<f64>,
    pub truth_normalised: Vec<f64>,
    pub predicted_normalised: Vec<f64>,
    pub squared_error: f64,
}

/// A whole file: the action's dimension names and the rows.
#[derive(Clone, Debug, PartialEq)]
pub struct Predictions {
    pub names: Vec<String>,
    pub rows: Vec<PredictionRow>,
}

const COLUMNS: [&str; 4] = [
    "true",
    "predicted",
    "true_normalised",
    "predicted_normalised",
];

fn header(names: &[String]) -> Vec<String> {
    let mut header = vec!["episode".to_string(), "action_id".into(), "repeat".into()];
    for prefix in COLUMNS {
        header.extend(names.iter().map(|n| format!("{prefix}_{n}")));
    }
    header.push("squared_error".into());
    header
}

impl Predictions {
    pub fn to_csv(&self) -> String {
        let mut out = header(&self.names).join(",");
        out.push('\n');
        for row in &self.rows {
            let _ = write!(out, "{},{},{}", row.episode, row.action_id, row.repeat);
            for values in [
                &row.truth,
                &row.predicted,
                &row.truth_normalised,
                &row.predicted_normalised,
            ] {
                for v in values {
                    let _ = write!(out, ",{v}");
                }
            }
            let _ = writeln!(out, ",{}", row.squared_error);
        }
        out
    }

    /// Parses a file's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RunError> {
        let bad = |line: usize, detail: String| RunError::Format {
            path: path.to_path_buf(),
            detail: format!("line {line}: {detail}"),
        };
        let mut lines = text.lines();
        let first: Vec<&str> = lines
            .next()
            .ok_or_else(|| bad(1, "empty: no header".into()))?
            .split(',')
            .collect();
        let dim = first.len().saturating_sub(4) / 4;
        let names: Vec<String> = first
            .get(3..3 + dim)
            .unwrap_or_default()
            .iter()
            .map(|c| c.strip_prefix("true_").unwrap_or(c).to_string())
            .collect();
        if dim == 0 || first != header(&names) {
            return Err(bad(
                1,
                "not a predictions header (episode,action_id,repeat, then true_, predicted_, true_normalised_ and predicted_normalised_ per dimension, then squared_error)".into(),
            ));
        }
        let mut rows = Vec::new();
        for (k, line) in lines.enumerate() {
            let number = k + 2;
            if line.is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != first.len() {
                return Err(bad(
                    number,
                    format!("{} cells for {} columns", cells.len(), first.len()),
                ));
            }
            let index = |i: usize| {
                cells[i].parse::<usize>().map_err(|_| {
                    bad(
                        number,
                        format!("{} is {:?}, not an index", first[i], cells[i]),
                    )
                })
            };
            let values = (3..cells.len())
                .map(|i| match cells[i].parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(bad(
                        number,
                        format!("{} is {:?}, not a finite number", first[i], cells[i]),
                    )),
                })
                .collect::<Result<Vec<f64>, RunError>>()?;
            let part = |j: usize| values[j * dim..(j + 1) * dim].to_vec();
            rows.push(PredictionRow {
                episode: index(0)?,
                action_id: index(1)?,
                repeat: index(2)?,
                truth: part(0),
                predicted: part(1),
                truth_normalised: part(2),
                predicted_normalised: part(3),
                squared_error: values[4 * dim],
            });
        }
        Ok(Predictions { names, rows })
    }
}

/// The predictions file at `path`.
pub fn read(path: &Path) -> Result<Predictions, RunError> {
    // Checked against the digests its directory recorded, where it recorded them.
    if let (Some(dir), Some(name)) = (path.parent(), path.file_name().and_then(|n| n.to_str())) {
        crate::train::digest::verify(dir, &[name])?;
    }
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    Predictions::parse(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Predictions {
        Predictions {
            names: vec!["vel".into(), "n".into()],
            rows: vec![
                PredictionRow {
                    episode: 7,
                    action_id: 3,
                    repeat: 1,
                    truth: vec![0.5, 3.0],
                    predicted: vec![0.625, 4.0],
                    truth_normalised: vec![0.25, 0.0],
                    predicted_normalised: vec![0.5, 1.0 / 3.0],
                    squared_error: 0.0625 + 1.0 / 9.0,
                },
                PredictionRow {
                    episode: 8,
                    action_id: 4,
                    repeat: 0,
                    truth: vec![1.1, 5.0],
                    predicted: vec![1.1, 5.0],
                    truth_normalised: vec![1.0, 1.0],
                    predicted_normalised: vec![1.0, 1.0],
                    squared_error: 0.0,
                },
            ],
        }
    }

    #[test]
    fn a_file_round_trips_exactly() {
        let p = sample();
        let text = p.to_csv();
        assert!(text.starts_with(
            "episode,action_id,repeat,true_vel,true_n,predicted_vel,predicted_n,true_normalised_vel,"
        ));
        assert_eq!(Predictions::parse(&text, Path::new("p.csv")).unwrap(), p);
    }

    #[test]
    fn damaged_files_are_refused_by_line_and_column() {
        let text = sample().to_csv();
        let path = Path::new("p.csv");
        let rows = [
            ("", "line 1: empty"),
            ("a,b,c\n", "line 1: not a predictions header"),
            (
                &text.replacen("0.625", "nan", 1),
                "line 2: predicted_vel is \"nan\"",
            ),
            (
                &text.replacen("7,3,1", "7,x,1", 1),
                "line 2: action_id is \"x\"",
            ),
            (&format!("{text}1,2,3\n"), "line 4: 3 cells for 12 columns"),
        ];
        for (input, want) in rows {
            let e = Predictions::parse(input, path).unwrap_err().to_string();
            assert!(e.contains(want), "{want:?} in {e:?}");
        }
    }
}
