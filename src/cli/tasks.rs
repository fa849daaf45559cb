//! `aurl tasks`: the five tasks as data.

use anyhow::Result;
use aurl_gym::TaskId;
use clap::Args;

#[derive(Args)]
pub struct TasksArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: TasksArgs) -> Result<()> {
    let specs: Vec<_> = TaskId::ALL.iter().map(|t| t.spec()).collect();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&specs)?);
        return Ok(());
    }
    for spec in &specs {
        println!(
            "{} ({}; alias {})",
            spec.name, spec.title, spec.reference_name
        );
        println!(
            "  tool {:?}, microphones: {}",
            spec.tool,
            spec.microphones.join(", ")
        );
        println!(
            "  clip {} s (reference code: {} samples at 44.1 kHz), envelope frame/hop {}/{}",
            spec.clip_seconds, spec.reference_clip_samples, spec.envelope_frame, spec.envelope_hop
        );
        println!("  home {:?}", spec.home);
        println!("  action:");
        let space = &spec.action_space;
        for i in 0..space.dim() {
            let kind = if space.integer[i] { "integer" } else { "" };
            println!(
                "    {:<16} [{}, {}] {kind}",
                space.names[i], space.low[i], space.high[i]
            );
        }
    }
    Ok(())
}
