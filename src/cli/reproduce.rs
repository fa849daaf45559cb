//! `aurl reproduce --scale demo|paper`: the paper's whole protocol (collection, pretraining,
//! every method and seed, the search, the rollouts, the data-scaling evaluations), then the
//! tables, the figure and the report; every stage cached, so a killed or changed run redoes
//! only what is missing or changed.

use super::command_line::AurlCommands;
use super::device::DeviceArgs;
use anyhow::{Context, Result, bail};
use aurl_learn::dataset::limits;
use aurl_pipeline::protocol::{Finished, Node, Protocol, Scale, Selection, rates, run_selected};
use aurl_pipeline::report;
use aurl_pipeline::slurm::{self, SlurmConfig, StageKind, Submitted};
use aurl_sim::{SimBackend, SimConfig};
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub struct ReproduceArgs {
    /// `demo` (one task, minutes on a CPU) or `paper` (the paper's scale: a GPU's work).
    #[arg(long, value_enum, default_value_t = Scale::Demo)]
    pub scale: Scale,
    /// A protocol of one's own (JSON, every field of `protocol.json` in a run's directory),
    /// instead of the scale's.
    #[arg(long, conflicts_with = "scale")]
    pub protocol: Option<PathBuf>,
    /// Where every stage, the tables and the report go; the same command there resumes.
    #[arg(long, default_value = "aurl-reproduce")]
    pub out: PathBuf,
    /// Parallel simulations and feature workers.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    pub jobs: usize,
    /// Print what the protocol would run (its stages, the episodes they simulate and the
    /// clips their training passes over), and run nothing.
    #[arg(long)]
    pub plan: bool,
    /// Make this stage alone (its name as `--plan`'s graph and `--status` give it), once the
    /// stages it reads have finished; `tables` writes the tables and the report once every
    /// stage has. What each job of `--submit` runs.
    #[arg(long, conflicts_with_all = ["plan", "submit"])]
    pub stage: Option<String>,
    /// With `--stage` of a collection, the search or the rollouts: make only shard K of M of it
    /// (`K/M`, K from 0; a collection's actions, or the test episodes), into
    /// `OUT/STAGE-shards/K`; a task of a scheduler's array.
    #[arg(
        long,
        value_name = "K/M",
        requires = "stage",
        conflicts_with = "merge_shards"
    )]
    pub shard: Option<aurl_learn::dataset::Shard>,
    /// With `--stage` of a collection, the search or the rollouts: make the stage from its M
    /// finished shards (a collection's merged, then split).
    #[arg(long, value_name = "M", requires = "stage")]
    pub merge_shards: Option<usize>,
    /// Hand every stage not yet done to a scheduler, each a job after the jobs of the stages it
    /// reads, and return.
    #[arg(long, value_enum, conflicts_with = "plan")]
    pub submit: Option<Scheduler>,
    /// With `--submit slurm`: each kind of stage's resources (TOML; see the README).
    #[arg(long, requires = "submit")]
    pub slurm_config: Option<PathBuf>,
    /// With `--submit`: write the scripts (and `OUT/slurm/submit.sh`, which submits them in
    /// order) and submit nothing.
    #[arg(long, requires = "submit")]
    pub dry_run: bool,
    /// Where each stage of the run in this directory stands: done, queued, running or failed,
    /// with its job and log; and what it has done so far.
    #[arg(long, value_name = "RUN", conflicts_with_all = ["plan", "submit", "stage"])]
    pub status: Option<PathBuf>,
    /// Add the paper's video baseline (Pre. video) to Table 1, with these ImageNet weights
    /// (torchvision's ResNet-18, `.pth` or safetensors; README, "Baselines"): every
    /// collection then stores five frames an episode.
    #[arg(long, value_name = "FILE")]
    pub video_weights: Option<PathBuf>,
    /// Add the paper's audio baseline (Pre. audio) to Table 1, with data2vec-audio-base's
    /// weights (its Hugging Face snapshot's directory, or its weights file).
    #[arg(long, value_name = "DIR")]
    pub audio_weights: Option<PathBuf>,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Scheduler {
    Slurm,
}

/// The protocol's workload as a table, with each stage kind's time on `device` projected from
/// the measured rates where one was measured at its settings, the totals, and the rates used.
pub fn print_plan(protocol: &Protocol, device: &str) -> Result<()> {
    let protocol = protocol.checked()?;
    let work = protocol.workload();
    let rates = rates::measured()?;
    println!(
        "| stage | stages | episodes | training clips | projected on {device} |\n|---|---|---|---|---|"
    );
    let mut used: Vec<&rates::Rate> = Vec::new();
    let (mut projected, mut unmeasured) = (0.0, Vec::new());
    for w in &work {
        let time = match rates::project(&rates, w, &protocol, device) {
            Some(p) => {
                projected += p.seconds;
                let n = match used.iter().position(|r| std::ptr::eq(*r, p.rate)) {
                    Some(n) => n,
                    None => {
                        used.push(p.rate);
                        used.len() - 1
                    }
                };
                format!("{} [{}]", rates::duration(p.seconds), n + 1)
            }
            None if w.episodes == 0 && w.training_clips == 0 => "nothing to run".into(),
            None => {
                unmeasured.push(w.kind.as_str());
                "no rate measured at these settings".into()
            }
        };
        println!(
            "| {} | {} | {} | {} | {time} |",
            w.kind, w.stages, w.episodes, w.training_clips
        );
    }
    let sum = |f: fn(&aurl_pipeline::protocol::Work) -> usize| {
        work.iter().fold(0usize, |t, w| t.saturating_add(f(w)))
    };
    println!(
        "\n{} stages, {} episodes, {} training clips",
        sum(|w| w.stages),
        sum(|w| w.episodes),
        sum(|w| w.training_clips)
    );
    println!(
        "projected on {device}: {}{}",
        rates::duration(projected),
        if unmeasured.is_empty() {
            String::new()
        } else {
            format!(
                " and what no rate was measured for ({})",
                unmeasured.join(", ")
            )
        }
    );
    for (n, r) in used.iter().enumerate() {
        println!(
            "[{}] {} a second on {} ({}, {}): {}",
            n + 1,
            r.per_s,
            if r.device == "host" {
                "the host's CPU"
            } else {
                &r.device
            },
            r.machine,
            r.date,
            r.measured
        );
    }
    Ok(())
}

/// The simulator every stage that simulates runs on.
fn simulator() -> SimBackend {
    SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    })
}

/// The stages of `protocol`'s run in `out`, in the order one machine makes them.
fn graph(protocol: &Protocol, out: &Path) -> Result<Vec<Node>> {
    let make_backend = || Ok(simulator());
    match run_selected(
        protocol,
        out,
        &burn::tensor::Device::flex().autodiff(),
        1,
        &make_backend,
        &AurlCommands,
        Selection::Graph,
    )? {
        Finished::Graph(nodes) => Ok(nodes),
        _ => unreachable!("a run of no stage ends with its graph"),
    }
}

/// Runs `protocol` into `out` and writes the report; prints each stage's time and the
/// report's path.
pub fn execute(protocol: &Protocol, out: &Path, device: &DeviceArgs, jobs: usize) -> Result<()> {
    execute_selected(protocol, out, device, jobs, Selection::All)
}

/// [`execute`] of the stages `selection` names.
fn execute_selected(
    protocol: &Protocol,
    out: &Path,
    device: &DeviceArgs,
    jobs: usize,
    selection: Selection,
) -> Result<()> {
    let start = Instant::now();
    // What `--plan` refuses, refused before the device or any stage starts.
    let protocol = &protocol.checked()?;
    limits::within("--jobs", jobs, 1, limits::MAX_JOBS).map_err(anyhow::Error::msg)?;
    let device = device.device()?;
    let make_backend = || Ok(simulator());
    let outcome = match run_selected(
        protocol,
        out,
        &device,
        jobs,
        &make_backend,
        &AurlCommands,
        selection,
    )? {
        Finished::Tables(outcome) => *outcome,
        Finished::Stage(name) => {
            println!(
                "stage {name}: finished in {:.1} s",
                start.elapsed().as_secs_f64()
            );
            return Ok(());
        }
        Finished::Graph(_) => unreachable!("a run of stages ends with a stage or the tables"),
    };
    // As a user types it: `aurl`, whatever path the binary was started by.
    let command = std::iter::once("aurl".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let page = report::write(&outcome, &command)?;
    println!("{}", outcome.table_1.to_markdown());
    println!("{}", outcome.table_2.to_markdown());
    for f in report::findings(&outcome) {
        println!(
            "- {}: {} ({})",
            f.claim,
            if f.holds { "holds" } else { "does not hold" },
            f.numbers
        );
    }
    // From 0.0: an empty sum of floats is -0.0.
    let ran = outcome
        .stages
        .iter()
        .filter(|s| s.ran)
        .fold(0.0, |t, s| t + s.seconds);
    println!(
        "\n{} stages ({} ran, {:.1} s of work; the rest reused); {:.1} s in all",
        outcome.stages.len(),
        outcome.stages.iter().filter(|s| s.ran).count(),
        ran,
        start.elapsed().as_secs_f64()
    );
    println!("report: {}", page.display());
    Ok(())
}

pub fn run(args: ReproduceArgs) -> Result<()> {
    if let Some(run) = &args.status {
        return print_status(run);
    }
    let protocol = match &args.protocol {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("{}: not a protocol", path.display()))?
        }
        None => Protocol::of(args.scale),
    };
    let absolute = |flag: &str, path: &Option<PathBuf>| -> Result<Option<PathBuf>> {
        path.as_ref()
            .map(|p| {
                std::fs::canonicalize(p)
                    .with_context(|| format!("--{flag} {}: no such file here", p.display()))
            })
            .transpose()
    };
    let protocol = Protocol {
        video_weights: absolute("video-weights", &args.video_weights)?.or(protocol.video_weights),
        audio_weights: absolute("audio-weights", &args.audio_weights)?.or(protocol.audio_weights),
        ..protocol
    };
    if args.plan {
        // The device a run would refuse, the plan refuses too.
        args.device.device()?;
        return print_plan(&protocol, &args.device.device);
    }
    if let Some(Scheduler::Slurm) = args.submit {
        return submit_slurm(&protocol, &args);
    }
    if let Some(stage) = args.stage.as_deref()
        && let Some(count) = args.shard.map(|s| s.count()).or(args.merge_shards)
    {
        let kind = StageKind::of(stage);
        if !kind.is_sharded() {
            bail!(
                "--shard and --merge-shards are for a collection (TASK/data), the search (TASK/search) or the rollouts (TASK/rollouts-sN), not {stage:?}"
            );
        }
        let most = kind.most_shards(&protocol);
        if !(1..=most).contains(&count) {
            bail!(
                "{stage} in {count} shards: 1 to {most}, one {} a shard at most",
                kind.shard_item()
            );
        }
    }
    let selection = match (args.stage, args.shard, args.merge_shards) {
        (Some(stage), Some(shard), _) => Selection::Shard { stage, shard },
        (Some(stage), None, Some(count)) => Selection::MergeShards { stage, count },
        (Some(stage), None, None) => Selection::Only(stage),
        (None, ..) => Selection::All,
    };
    execute_selected(&protocol, &args.out, &args.device, args.jobs, selection)
}

/// `--submit slurm`: every stage not done as a job, and the tables after them.
fn submit_slurm(protocol: &Protocol, args: &ReproduceArgs) -> Result<()> {
    let protocol = protocol.checked()?;
    let config = match &args.slurm_config {
        Some(path) => SlurmConfig::read(path)?,
        None => SlurmConfig::default(),
    };
    for kind in StageKind::ALL.into_iter().filter(|k| k.is_sharded()) {
        let shards = config.resources(kind).shards.unwrap_or(1);
        let most = kind.most_shards(&protocol);
        if shards > most {
            bail!(
                "[{}] shards = {shards}, but the protocol has {most} {}s: at most one shard each",
                kind.as_str(),
                kind.shard_item()
            );
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // Absolute, as every node reads it.
    let run = std::path::absolute(&args.out).with_context(|| format!("{}", args.out.display()))?;
    let aurl = match &config.aurl {
        Some(path) => path.clone(),
        None => std::env::current_exe()
            .context("finding this aurl's path for the jobs")?
            .display()
            .to_string(),
    };
    // Before the run's protocol.json is written: a second submission changes nothing.
    let _lock = slurm::lock(&run)?;
    let nodes = graph(&protocol, &run)?;
    let submitted = slurm::submit(&run, &nodes, &config, &aurl, args.dry_run)?;
    println!("| stage | job |\n|---|---|");
    for (stage, how) in &submitted {
        let job = match how {
            Submitted::Done => "done before".to_string(),
            Submitted::Queued(id) => format!("{id} (submitted before, not yet ended)"),
            Submitted::New(id) => id.clone(),
            Submitted::Written => "script written".to_string(),
        };
        println!("| {stage} | {job} |");
    }
    let dir = slurm::slurm_dir(&run);
    if args.dry_run {
        println!(
            "\nnothing submitted; the scripts are in {}, and {} submits them in order",
            dir.display(),
            dir.join("submit.sh").display()
        );
    } else {
        println!(
            "\nlogs in {}; `aurl reproduce --status {}` says where each stage stands",
            dir.join("logs").display(),
            run.display()
        );
    }
    Ok(())
}

/// `--status RUN`: a table of every stage of the run in `run`.
pub fn print_status(run: &Path) -> Result<()> {
    let path = run.join("protocol.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let protocol: Protocol = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a protocol", path.display()))?;
    let run = std::path::absolute(run).with_context(|| format!("{}", run.display()))?;
    let nodes = graph(&protocol, &run)?;
    let stages = slurm::status(&run, &nodes, &protocol)?;
    println!("| stage | state | job | progress | log |\n|---|---|---|---|---|");
    for s in &stages {
        println!(
            "| {} | {} | {} | {} | {} |",
            s.stage,
            s.state,
            s.job.as_deref().unwrap_or("-"),
            s.progress.as_deref().unwrap_or("-"),
            s.log.display()
        );
    }
    let done = stages.iter().filter(|s| s.state == "done").count();
    println!("\n{done} of {} done", stages.len());
    Ok(())
}
