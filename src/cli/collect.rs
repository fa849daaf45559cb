//! `aurl collect`: the paper's collection (unique actions x repeats), in simulation or on a
//! UR10 (`--backend ur10`), into a dataset directory, resumable.

use super::backend::{BackendArgs, BackendKind};
use super::command_line::CommandLine;
use super::parse_task;
use anyhow::Result;
use aurl_learn::collect::{Plan, collect};
use aurl_learn::dataset::{FrameSpec, Shard};
use aurl_real::backend::RealBackend;
use aurl_sim::SimBackend;
use aurl_sim_rapier::RapierBackend;
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub struct CollectArgs {
    /// Task name or alias (see `aurl tasks`).
    #[arg(long)]
    task: String,
    /// Unique actions to draw (the paper: 1000 per task).
    #[arg(long)]
    actions: usize,
    /// Executions of each action, with a reset between (the paper: 5).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// The dataset directory; rerunning the same command there resumes it.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the action draws and of every episode.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Parallel simulations (one MuJoCo data each); a robot is one.
    #[arg(long)]
    jobs: Option<usize>,
    /// Collect only the unique actions whose id is K modulo M (K counted from 0), e.g. one
    /// shard per job of a cluster's job array; `aurl dataset merge` joins them.
    #[arg(long, default_value = "0/1")]
    shard: Shard,
    /// Check every unique action as the robot would before sending it (limits, workspace,
    /// collisions with the cell) and print the URScript; connect to nothing, move nothing.
    #[arg(long)]
    dry_run: bool,
    /// Draw these parameters afresh for every episode (domain randomisation): a TOML file of
    /// masses, frictions, contact softness and rebound, joint stiffness and damping,
    /// microphone positions and sound parameters ("Sim to real" in the README). Each row
    /// records its draws. Simulators only.
    #[arg(long)]
    randomize: Option<PathBuf>,
    /// Store N frames of every episode from the cell's third-person camera, equally spaced
    /// through the clip (PNG beside its WAV, listed in its row; the paper's video baseline
    /// takes 5). Simulators only; a backend without a camera is refused before it starts.
    #[arg(long, value_name = "N")]
    frames: Option<usize>,
    /// The stored frames' size, WIDTHxHEIGHT (the ImageNet networks' 224x224 by default).
    #[arg(long, default_value = "224x224", value_parser = super::parse_size, requires = "frames")]
    frame_size: (u32, u32),
    #[command(flatten)]
    backend: BackendArgs,
}

/// The `aurl collect` command that collects `plan` into `out` (in simulation, the default
/// jobs).
pub fn command_line(plan: &Plan, out: &Path) -> CommandLine {
    let shard = plan.shard;
    let line = CommandLine::aurl(&["collect"])
        .arg("task", plan.spec.name)
        .arg("actions", plan.actions)
        .arg("repeats", plan.repeats)
        .path("out", out)
        .arg("seed", plan.seed);
    let line = match plan.frames {
        Some(f) => line
            .arg("frames", f.count)
            .arg("frame-size", format!("{}x{}", f.width, f.height)),
        None => line,
    };
    if shard == Shard::WHOLE {
        line
    } else {
        line.arg("shard", format!("{}/{}", shard.index(), shard.count()))
    }
}

/// `--dry-run`: the reset program, then per unique action its checks and its program.
fn dry_run(args: &CollectArgs, spec: &aurl_gym::TaskSpec) -> Result<()> {
    let mut backend = args.backend.clone();
    backend.host.get_or_insert_with(|| "localhost".into());
    let config = backend.real_config(spec)?;
    println!("{}", aurl_gym::ur::reset_script(spec)?);
    let actions = aurl_learn::collect::draw_actions(spec, args.actions, args.seed)?;
    let mut refused = 0;
    for (id, action) in actions.iter().enumerate() {
        let t = aurl_gym::trajectory(spec, action)?;
        match RealBackend::dry_run(&t, &spec.home, &config) {
            Ok(run) => {
                println!(
                    "# action {id} {action:?}: passes; the program runs {:.3} s, the flange stays within x {:.3} ... {:.3}, y {:.3} ... {:.3}, z {:.3} ... {:.3} m (base frame); closest to the cell: {}",
                    run.preflight.duration_s,
                    run.preflight.flange_min[0],
                    run.preflight.flange_max[0],
                    run.preflight.flange_min[1],
                    run.preflight.flange_max[1],
                    run.preflight.flange_min[2],
                    run.preflight.flange_max[2],
                    run.clearance
                );
                println!("{}", run.script);
            }
            Err(e) => {
                refused += 1;
                println!("# action {id} {action:?}: REFUSED: {e}\n");
            }
        }
    }
    println!(
        "# {} of {} unique actions pass; nothing was sent",
        actions.len() - refused,
        actions.len()
    );
    if refused > 0 {
        anyhow::bail!("{refused} of {} actions would be refused", actions.len());
    }
    Ok(())
}

pub fn run(args: CollectArgs) -> Result<()> {
    let spec = parse_task(&args.task)?;
    if args.dry_run {
        return dry_run(&args, &spec);
    }
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let jobs = args.backend.jobs(args.jobs)?;
    let plan = Plan {
        spec: spec.clone(),
        actions: args.actions,
        repeats: args.repeats,
        seed: args.seed,
        shard: args.shard,
        jobs,
        command,
        variation: args
            .randomize
            .as_deref()
            .map(aurl_gym::Variation::read)
            .transpose()?,
        frames: args.frames.map(|count| FrameSpec {
            count,
            width: args.frame_size.0,
            height: args.frame_size.1,
        }),
    };
    let bar = super::progress::counter(spec.name, "episodes");
    let start = Instant::now();
    let progress = super::progress::reporter(&bar);
    let summary = match args.backend.backend {
        BackendKind::Ur10 => {
            let real = args.backend.real_config(&spec)?;
            collect(
                &args.out,
                &plan,
                || RealBackend::connect(real.clone()),
                &progress,
            )?
        }
        BackendKind::Sim => {
            let config = args.backend.sim_config()?;
            collect(
                &args.out,
                &plan,
                || Ok::<_, aurl_sim::SimError>(SimBackend::new(config.clone())),
                &progress,
            )?
        }
        BackendKind::Rapier => {
            let config = args.backend.rapier_config()?;
            collect(
                &args.out,
                &plan,
                || Ok::<_, aurl_sim_rapier::RapierError>(RapierBackend::new(config.clone())),
                &progress,
            )?
        }
    };
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "{}: {} episodes in {} ({} already there, {} collected in {seconds:.1} s, {:.1} episodes/s; {} stopped early, their rows say why)",
        spec.name,
        summary.total,
        args.out.display(),
        summary.resumed,
        summary.collected,
        summary.collected as f64 / seconds.max(1e-9),
        summary.faults
    );
    if !summary.redone.is_empty() {
        println!(
            "recorded again, being damaged: {} episodes",
            summary.redone.len()
        );
        for why in &summary.redone {
            println!("  {why}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_parses_back_to_the_plan() {
        let plan = Plan {
            spec: aurl_gym::TaskId::Rattling.spec(),
            actions: 30,
            repeats: 2,
            seed: 9,
            shard: Shard::new(1, 3).unwrap(),
            jobs: 2,
            command: String::new(),
            variation: None,
            frames: Some(FrameSpec {
                count: 5,
                width: 160,
                height: 120,
            }),
        };
        let line = command_line(&plan, Path::new("/data/rattling"));
        let args: CollectArgs = crate::cli::command_line::parse(&line, 1);
        assert_eq!(parse_task(&args.task).unwrap().name, plan.spec.name);
        assert_eq!(
            (args.actions, args.repeats, args.seed, args.shard),
            (plan.actions, plan.repeats, plan.seed, plan.shard)
        );
        assert_eq!(args.out, Path::new("/data/rattling"));
        assert_eq!((args.frames, args.frame_size), (Some(5), (160, 120)));
        assert!(!args.dry_run);
    }
}
