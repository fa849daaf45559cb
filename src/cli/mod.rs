pub mod demo;
pub mod sim;
pub mod tasks;

use anyhow::{Context, Result, bail};
use aurl_gym::{TaskId, TaskSpec};

/// Parses a task name or alias, with the list of valid ones in the error.
pub fn parse_task(name: &str) -> Result<TaskSpec> {
    Ok(name.parse::<TaskId>()?.spec())
}

/// Parses `a,b,c` into an action vector and checks it against the task's action space.
pub fn parse_action(spec: &TaskSpec, text: &str) -> Result<Vec<f64>> {
    let values = text
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .with_context(|| format!("'{}' in --action is not a number", v.trim()))
        })
        .collect::<Result<Vec<f64>>>()?;
    if let Err(e) = spec.check_action(&values) {
        bail!(
            "--action for {}: {e} (the action is {})",
            spec.name,
            spec.action_space.names.join(", ")
        );
    }
    Ok(values)
}
