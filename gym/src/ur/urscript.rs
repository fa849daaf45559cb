//! The URScript programs a task's motion becomes, written once: the real backend sends them to
//! the controller's secondary interface, the emulated controller parses the same subset, and
//! `--dry-run` prints them. An episode is, as the authors' collector sent it, a `sync()` (the
//! program starts on a controller tick), the trajectory's `speedj` rows, each returning once its
//! target speed is reached, then its `stopj`; a reset is the task's `movej` moves. The waits
//! after a program are the client's, not the script's.

use crate::primitive::{Movej, Trajectory};
use crate::robot::JointVector;
use crate::task::TaskSpec;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum ScriptError {
    #[error("{what} is {value}: a program is made of finite numbers only")]
    NotFinite { what: String, value: f64 },
}

fn number(what: impl Fn() -> String, v: f64) -> Result<String, ScriptError> {
    if !v.is_finite() {
        return Err(ScriptError::NotFinite {
            what: what(),
            value: v,
        });
    }
    // No "-0.000000": the same motion always reads the same.
    let v = if v == 0.0 { 0.0 } else { v };
    Ok(format!("{v:.6}"))
}

fn vector(what: impl Fn() -> String, q: &JointVector) -> Result<String, ScriptError> {
    let items = q
        .iter()
        .enumerate()
        .map(|(j, &v)| number(|| format!("{}, joint {j}", what()), v))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(format!("[{}]", items.join(", ")))
}

/// The program of one episode: `sync()`, the trajectory's `speedj` rows and its `stopj`.
pub fn episode_script(trajectory: &Trajectory) -> Result<String, ScriptError> {
    let mut out = format!(
        "# aurl: {} episode, action {:?}\ndef aurl_episode():\n  sync()\n",
        trajectory.task, trajectory.action
    );
    for (k, row) in trajectory.rows.iter().enumerate() {
        let what = || format!("row {k}'s speed");
        out.push_str(&format!(
            "  speedj({}, {})\n",
            vector(what, &row.qd)?,
            number(|| format!("row {k}'s acceleration"), row.acc)?
        ));
    }
    out.push_str(&format!(
        "  stopj({})\nend\n",
        number(|| "the stop's deceleration".into(), trajectory.stop_acc)?
    ));
    Ok(out)
}

fn movej_line(k: usize, m: &Movej) -> Result<String, ScriptError> {
    Ok(format!(
        "  movej({}, a={}, v={})\n",
        vector(|| format!("move {k}'s target"), &m.q)?,
        number(|| format!("move {k}'s acceleration"), m.a)?,
        number(|| format!("move {k}'s speed"), m.v)?
    ))
}

/// The program that brings the arm home for `task`: its reset moves in order.
pub fn reset_script(task: &TaskSpec) -> Result<String, ScriptError> {
    let mut out = format!("# aurl: {} reset\ndef aurl_reset():\n", task.id);
    for (k, m) in task.reset_moves.iter().enumerate() {
        out.push_str(&movej_line(k, m)?);
    }
    out.push_str("end\n");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitive::trajectory;
    use crate::task::TaskId;
    use std::path::PathBuf;

    fn expected(name: &str) -> String {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/urscript")
            .join(name);
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    /// Each task's programs for the middle of its action space equal the committed, reviewed
    /// files under `gym/tests/fixtures/urscript/`.
    #[test]
    fn each_task_s_programs_equal_the_reviewed_files() {
        for task in TaskId::ALL {
            let spec = task.spec();
            let t = trajectory(&spec, &spec.action_space.center()).unwrap();
            assert_eq!(
                episode_script(&t).unwrap(),
                expected(&format!("{task}.episode.script")),
                "{task}"
            );
            assert_eq!(
                reset_script(&spec).unwrap(),
                expected(&format!("{task}.reset.script")),
                "{task}"
            );
        }
    }

    #[test]
    fn a_non_finite_number_is_refused_by_where_it_is() {
        let spec = TaskId::Swatting.spec();
        let mut t = trajectory(&spec, &spec.action_space.center()).unwrap();
        t.rows[0].qd[1] = f64::NAN;
        let err = episode_script(&t).unwrap_err().to_string();
        assert!(
            err.contains("row 0's speed, joint 1") && err.contains("NaN"),
            "{err}"
        );
        t.rows[0].qd[1] = 1.0;
        t.stop_acc = f64::INFINITY;
        let err = episode_script(&t).unwrap_err().to_string();
        assert!(err.contains("stop's deceleration"), "{err}");
    }
}
