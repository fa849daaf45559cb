//! The paper's protocol as one command (`aurl reproduce`, and `aurl demo` at the demo scale):
//! per task, collection and split; BYOL pretraining of each variant and seed, and of each
//! method beyond the paper; every method of
//! Table 1 at every seed; the search; the rollouts of Table 2 at every seed; the data-scaling
//! evaluations; then the tables, the figure and the report. Each step is a [`stage::Stages`]
//! stage, cached by a fingerprint of its settings and of the stages it reads, so a killed or
//! changed run redoes only what is missing or changed. The stages are the same functions the
//! single commands call (`aurl collect`, `pretrain`, `probe`, ...), so a number in the report
//! can be remade by hand with the command it names.

mod check;
pub mod rates;
pub mod stage;
mod workload;

pub use workload::Work;

use crate::plot::{ScalingSeries, plot_pretraining_curve, plot_scaling, plot_training_curve};
use anyhow::{Context, Result, bail};
use aurl_gym::{RobotBackend, TaskId};
use aurl_learn::collect::{Plan, collect};
use aurl_learn::dataset::{FrameSpec, Shard, merge, split};
use aurl_learn::eval::rollout::{
    MethodActions, RolloutPlan, VIDEO_FPS, VIDEO_SIZE, rollouts, rollouts_merge, rollouts_shard,
};
use aurl_learn::eval::search::{SearchConfig, SearchPlan, search, search_merge, search_shard};
use aurl_learn::eval::tables::{Entry, PAPER_TASKS, Table, label, table_1, table_2};
use aurl_learn::train::method::SslMethod;
use aurl_learn::train::run::RunDir;
use aurl_learn::train::run::config::{CropSize, PretrainConfig};
use aurl_learn::train::run::evaluate::{EvalConfig, Method, evaluate};
use aurl_learn::train::run::predictions;
use aurl_learn::train::run::pretrain::PretrainRun;
use aurl_learn::train::views::Variant;
use burn::tensor::Device;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
pub use stage::{Node, Selection, TABLES, shard_dir, shards_dir};
use stage::{Stage, Stages};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How much of the protocol runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Scale {
    /// One task, a few hundred episodes, a width-0.125 encoder: minutes on 2 cores.
    Demo,
    /// The paper's: 5 tasks x 1 000 actions x 5 repeats, 1 000 BYOL epochs at batch 1 024,
    /// the full-width encoder (a GPU's work).
    Paper,
}

/// Every setting of a protocol run; all of it keys the stages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    pub scale: Scale,
    pub tasks: Vec<String>,
    pub actions: usize,
    pub repeats: usize,
    pub collect_seed: u64,
    pub test_actions: usize,
    pub split_seed: u64,
    pub preset: String,
    /// Training seeds: every learned method (and Random) runs once per seed.
    pub seeds: Vec<u64>,
    /// BYOL variants pretrained per task (`all`: once, over every task).
    pub variants: Vec<Variant>,
    /// Self-supervised methods beyond the paper's BYOL (`simsiam`), each pretrained on every
    /// task and seed as AuRL is (variant `aurl`, the same settings) and probed: Table 1 rows
    /// labelled as beyond the paper. Absent in protocol files written before it: none.
    #[serde(default)]
    pub beyond: Vec<SslMethod>,
    pub width: f64,
    pub pretrain_epochs: usize,
    pub pretrain_batch: usize,
    pub warmup_epochs: usize,
    pub probe_epochs: usize,
    pub probe_batch: usize,
    pub probe_lr: f64,
    pub supervised_epochs: usize,
    pub supervised_batch: usize,
    pub supervised_lr: f64,
    /// The data-scaling figure's sizes (unique train actions) below the whole train split,
    /// which is the figure's last point (Table 1's runs).
    pub scaling_sizes: Vec<usize>,
    pub search: SearchConfig,
    pub rollout_seed: u64,
    /// Pre. video's ImageNet ResNet-18 weights (torchvision's, a file the user gives): when
    /// given, every collection stores five frames an episode and Table 1 has the paper's
    /// video baseline. Absent: neither.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub video_weights: Option<PathBuf>,
    /// Pre. audio's data2vec weights (a Hugging Face snapshot's directory or its weights
    /// file, which the user gives): when given, Table 1 has the paper's audio baseline.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub audio_weights: Option<PathBuf>,
}

/// The frames a protocol with Pre. video collects: the paper's five, at the ImageNet
/// networks' 224 x 224.
pub const VIDEO_FRAMES: FrameSpec = FrameSpec {
    count: 5,
    width: 224,
    height: 224,
};

impl Protocol {
    pub fn of(scale: Scale) -> Self {
        match scale {
            Scale::Demo => Protocol {
                scale,
                tasks: vec![TaskId::Shaking.name().into()],
                actions: 200,
                repeats: 2,
                collect_seed: 1,
                test_actions: 40,
                split_seed: 42,
                preset: "reference-code".into(),
                seeds: vec![0, 1, 2],
                variants: vec![Variant::Aurl, Variant::Aa],
                beyond: vec![SslMethod::SimSiam],
                width: 0.125,
                pretrain_epochs: 40,
                pretrain_batch: 64,
                warmup_epochs: 4,
                probe_epochs: 300,
                probe_batch: 64,
                probe_lr: 1e-3,
                supervised_epochs: 20,
                supervised_batch: 64,
                supervised_lr: 1e-3,
                scaling_sizes: vec![20, 60],
                search: SearchConfig {
                    budget: 24,
                    population: 8,
                    elite: 0.25,
                    seed: 11,
                },
                rollout_seed: 7,
                video_weights: None,
                audio_weights: None,
            },
            Scale::Paper => Protocol {
                scale,
                tasks: PAPER_TASKS.iter().map(|t| t.name().to_string()).collect(),
                actions: 1000,
                repeats: 5,
                collect_seed: 0,
                test_actions: 200,
                split_seed: 42,
                preset: "paper".into(),
                seeds: vec![0, 1, 2],
                variants: vec![Variant::Aurl, Variant::Act, Variant::Aa, Variant::All],
                // The paper's scale runs the paper's methods: another method there is a GPU's
                // days more, asked for with `beyond = ["simsiam"]` in a protocol file.
                beyond: vec![],
                width: 1.0,
                pretrain_epochs: 1000,
                pretrain_batch: 1024,
                warmup_epochs: 10,
                probe_epochs: 100,
                probe_batch: 1024,
                probe_lr: 1e-4,
                supervised_epochs: 100,
                supervised_batch: 1024,
                supervised_lr: 1e-4,
                scaling_sizes: vec![25, 50, 100, 200, 400],
                search: SearchConfig {
                    budget: 64,
                    population: 16,
                    elite: 0.25,
                    seed: 11,
                },
                rollout_seed: 7,
                video_weights: None,
                audio_weights: None,
            },
        }
    }
}

/// The rows of Table 1, in the paper's order (then those beyond the paper): label, and how
/// each is made.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Row {
    Random,
    Oracle,
    Sup,
    SupAug,
    /// The paper's audio baseline, where the protocol has data2vec's weights.
    PreAudio,
    /// The paper's video baseline, where the protocol has ImageNet weights.
    PreVideo,
    Aurl(Variant),
    /// Another self-supervised method, pretrained as AuRL is and probed.
    Beyond(SslMethod),
}

impl Row {
    fn label(self) -> String {
        match self {
            Row::Random => label::RANDOM.into(),
            Row::Oracle => label::ORACLE.into(),
            Row::Sup => label::SUP.into(),
            Row::SupAug => label::SUP_AUG.into(),
            Row::PreAudio => label::PRETRAINED_AUDIO.into(),
            Row::PreVideo => label::PRETRAINED_VIDEO.into(),
            Row::Aurl(Variant::Aurl) => label::AURL.into(),
            Row::Aurl(Variant::Act) => label::AURL_ACT.into(),
            Row::Aurl(Variant::Aa) => label::AURL_AA.into(),
            Row::Aurl(Variant::All) => label::AURL_ALL.into(),
            Row::Beyond(method) => label::beyond(method.label()),
        }
    }

    /// The row's name in stage directories and rollout files.
    fn slug(self) -> String {
        match self {
            Row::Beyond(method) => method.name().to_string(),
            Row::PreAudio => Method::PreAudio.name().to_string(),
            Row::PreVideo => Method::PreVideo.name().to_string(),
            _ => self.label().to_lowercase().replace('+', "-"),
        }
    }

    /// The method and variant of its pretraining, for the rows that probe one.
    fn pretrained(self) -> Option<(SslMethod, Variant)> {
        match self {
            Row::Aurl(v) => Some((SslMethod::Byol, v)),
            Row::Beyond(method) => Some((method, Variant::Aurl)),
            _ => None,
        }
    }

    /// The data-scaling figure's methods, evaluated at each of its sizes too.
    fn scaled(self) -> bool {
        matches!(self, Row::Sup | Row::SupAug | Row::Aurl(Variant::Aurl))
    }

    /// Table 2's methods (the paper's), of those that ran.
    fn rolled_out(self) -> bool {
        !matches!(
            self,
            Row::Aurl(Variant::Act | Variant::All) | Row::Beyond(_) | Row::PreAudio | Row::PreVideo
        )
    }
}

/// Keys the training and evaluation stages beside their configurations: raised whenever a
/// change to aurl's code changes what those stages compute from the same settings (as when the
/// probe's head came to be seeded by the probe), so that a run directory made by older code
/// makes them anew instead of mixing old and new results. (The simulation's stages are keyed
/// by aurl's version.)
const RESULTS_REVISION: u32 = 2;

/// The produced sounds the protocol's rollouts keep per method: the report shows three.
pub const KEPT_SOUNDS: usize = 5;

/// The command line that remakes each kind of stage by hand, as its caller's command-line tool
/// spells it: a stage records it, and the report prints it beside the stage. The `aurl`
/// command's own (`aurl collect ...`) are written beside its parsers, which its tests parse
/// them back with.
pub trait StageCommands {
    fn collect(&self, plan: &Plan, out: &Path) -> String;
    fn split(&self, dataset: &Path, test_actions: usize, seed: u64) -> String;
    fn pretrain(&self, config: &PretrainConfig, run: &Path) -> String;
    fn evaluate(&self, config: &EvalConfig, out: &Path) -> String;
    fn search(&self, plan: &SearchPlan) -> String;
    fn rollout(&self, plan: &RolloutPlan, methods: &[(String, PathBuf)]) -> String;
}

/// Everything the report needs of a finished run.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub protocol: Protocol,
    pub root: PathBuf,
    pub table_1: Table,
    pub table_2: Table,
    /// Per task: the data-scaling points of each method (size, mean, spread).
    pub scaling: BTreeMap<String, Vec<ScalingSeries>>,
    /// Per task: the datasets' directories (for the report's sounds and fingerprints).
    pub datasets: BTreeMap<String, PathBuf>,
    /// Per task, seed 0's pretraining runs and evaluation directories by label.
    pub runs: BTreeMap<String, BTreeMap<String, PathBuf>>,
    pub stages: Vec<stage::StageLog>,
}

/// What one stage does, shown on the progress line.
struct Progress {
    bar: ProgressBar,
}

impl Progress {
    fn new(total: usize) -> Self {
        let bar = ProgressBar::new(total as u64).with_style(
            ProgressStyle::with_template("[{bar:30}] stage {pos}/{len} {elapsed_precise} {msg}")
                .expect("the template is valid")
                .progress_chars("=> "),
        );
        Progress { bar }
    }

    fn stage(&self, name: &str) {
        self.bar.set_message(name.to_string());
    }

    fn detail(&self, name: &str, detail: &str) {
        self.bar.set_message(format!("{name}: {detail}"));
    }

    fn done(&self) {
        self.bar.inc(1);
    }
}

impl Protocol {
    /// The methods each rollouts stage rolls out, once per test recording: Table 2's rows, the
    /// search and the truth.
    pub fn rolled_out_methods(&self) -> usize {
        self.rows().iter().filter(|r| r.rolled_out()).count() + 2
    }

    /// The test recordings of each task's split.
    pub fn test_episodes(&self) -> usize {
        self.test_actions * self.repeats
    }

    /// Table 1's rows for this protocol's variants, in the paper's order, then the methods
    /// beyond the paper.
    fn rows(&self) -> Vec<Row> {
        [Row::Random, Row::Oracle, Row::Sup, Row::SupAug]
            .into_iter()
            .chain(self.audio_weights.is_some().then_some(Row::PreAudio))
            .chain(self.video_weights.is_some().then_some(Row::PreVideo))
            .chain(self.variants.iter().map(|&v| Row::Aurl(v)))
            .chain(self.beyond.iter().map(|&m| Row::Beyond(m)))
            .collect()
    }

    /// The configuration of every training stage a run of this (checked) protocol makes for
    /// `task` at `seed` on the dataset in `data`: each pretraining (into `run_dir` of its stage
    /// name), then each evaluation of Table 1 and of the data-scaling points, reading those
    /// pretrainings. What the commands the report prints must remake; the `aurl` command's
    /// tests parse its own back into these.
    pub fn training_configs(
        &self,
        task: &str,
        data: &Path,
        seed: u64,
        run_dir: &dyn Fn(&str) -> PathBuf,
    ) -> (Vec<PretrainConfig>, Vec<EvalConfig>) {
        let stage = |name: &str, dir: PathBuf| Stage {
            name: name.into(),
            dir,
            fingerprint: "-".into(),
        };
        let data = stage(&format!("{task}/data"), data.to_path_buf());
        let mut pretrainings = Vec::new();
        let mut pretrained: Pretrained = BTreeMap::new();
        for (method, variant) in self.pretrainings() {
            let name = format!(
                "{task}/pretrain-{}-s{seed}",
                pretraining_name(method, variant)
            );
            let config = pretrain_config(self, vec![data.dir.clone()], method, variant, seed);
            pretrained.insert(
                (task.to_string(), method, variant, seed),
                stage(&name, run_dir(&name)),
            );
            pretrainings.push(config);
        }
        let mut evaluations = Vec::new();
        for row in self.rows() {
            let mut sizes = vec![None];
            if row.scaled() {
                sizes.extend(self.scaling_sizes.iter().map(|&n| Some(n)));
            }
            for size in sizes {
                let (config, _) = eval_config(self, row, &data, &pretrained, task, seed, size);
                evaluations.push(config);
            }
        }
        (pretrainings, evaluations)
    }

    /// Every pretraining's method and variant: BYOL's variants, then each method beyond the
    /// paper as AuRL.
    fn pretrainings(&self) -> Vec<(SslMethod, Variant)> {
        self.variants
            .iter()
            .map(|&v| (SslMethod::Byol, v))
            .chain(self.beyond.iter().map(|&m| (m, Variant::Aurl)))
            .collect()
    }
}

/// Runs the protocol under `root`, every backend made by `make_backend` (the stages that
/// simulate: the collection, the search, the rollouts), each stage's command line in the words
/// of `commands`. One phase after another, each a method of [`Run`]: collection and split,
/// pretraining, Table 1's evaluations, the search, Table 2's rollouts, then the tables,
/// figures and what the report reads.
pub fn run<B, F>(
    protocol: &Protocol,
    root: &Path,
    device: &Device,
    jobs: usize,
    make_backend: &F,
    commands: &dyn StageCommands,
) -> Result<Outcome>
where
    B: RobotBackend + Send,
    F: Fn() -> Result<B, B::Error>,
{
    match run_selected(
        protocol,
        root,
        device,
        jobs,
        make_backend,
        commands,
        Selection::All,
    )? {
        Finished::Tables(outcome) => Ok(*outcome),
        _ => unreachable!("a run of every stage ends with the tables"),
    }
}

/// What a run of a [`Selection`] ends with.
pub enum Finished {
    /// Every stage had finished: the tables and what the report reads.
    Tables(Box<Outcome>),
    /// The one stage selected, made (or found made).
    Stage(String),
    /// The graph, every stage in the order a run on one machine makes them.
    Graph(Vec<Node>),
}

/// [`run`] of the stages `selection` names: all of them, one (a scheduler's job: the stages
/// it reads must have finished; its name [`TABLES`] writes the tables once every stage has),
/// or none, for the graph. Every stage's name and fingerprint come from the protocol alone,
/// so any one of them can be made without the others' work.
pub fn run_selected<B, F>(
    protocol: &Protocol,
    root: &Path,
    device: &Device,
    jobs: usize,
    make_backend: &F,
    commands: &dyn StageCommands,
    selection: Selection,
) -> Result<Finished>
where
    B: RobotBackend + Send,
    F: Fn() -> Result<B, B::Error>,
{
    let protocol = &protocol.checked()?;
    std::fs::create_dir_all(root).with_context(|| format!("creating {}", root.display()))?;
    // Absolute, so that the paths the stages record hold from any working directory.
    let root = &std::path::absolute(root).with_context(|| format!("{}", root.display()))?;
    let path = root.join("protocol.json");
    let text = serde_json::to_string_pretty(protocol).expect("protocols serialise");
    aurl_gym::write_atomic(&path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    let mut run = Run {
        protocol,
        stages: Stages::selecting(root, selection.clone()),
        progress: Progress::new(protocol.workload().iter().map(|w| w.stages).sum()),
        device,
        jobs,
        commands,
    };
    let data = run.collect(make_backend)?;
    let pretrained = run.pretrain(&data)?;
    let mut evaluations = run.evaluate(&data, &pretrained)?;
    let searched = run.search(&data, make_backend, &mut evaluations.entries)?;
    let entries_2 = run.roll_out(&data, &evaluations, &searched, make_backend)?;
    run.progress.bar.finish_and_clear();
    match selection {
        Selection::All => {}
        Selection::Graph => return Ok(Finished::Graph(run.stages.graph)),
        Selection::Only(name) if name == TABLES => run.stages.require_all_finished()?,
        Selection::Only(name)
        | Selection::MergeShards { stage: name, .. }
        | Selection::Shard { stage: name, .. } => {
            if !run.stages.graph.iter().any(|n| n.name == name) {
                bail!(
                    "the protocol has no stage {name:?}; its stages are {}, and {TABLES}",
                    run.stages
                        .graph
                        .iter()
                        .map(|n| n.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            return Ok(Finished::Stage(name));
        }
    }
    let outcome = run.tables(root, &data, &pretrained, &evaluations, entries_2)?;
    Ok(Finished::Tables(Box::new(outcome)))
}

/// A protocol's run in progress: what every phase reads.
struct Run<'a> {
    protocol: &'a Protocol,
    stages: Stages,
    progress: Progress,
    device: &'a Device,
    jobs: usize,
    commands: &'a dyn StageCommands,
}

/// Table 1's evaluation stages by (task, label, seed), their entries, and the data-scaling
/// points.
struct Evaluations {
    evaluated: BTreeMap<(String, String, u64), Stage>,
    entries: Vec<Entry>,
    scaling: ScalingPoints,
}

impl Run<'_> {
    /// Collection and split, per task.
    fn collect<B, F>(&mut self, make_backend: &F) -> Result<BTreeMap<String, Stage>>
    where
        B: RobotBackend + Send,
        F: Fn() -> Result<B, B::Error>,
    {
        let (protocol, jobs, commands) = (self.protocol, self.jobs, self.commands);
        let (stages, progress) = (&mut self.stages, &self.progress);
        // Collection and split, per task.
        let mut data: BTreeMap<String, Stage> = BTreeMap::new();
        for task in &protocol.tasks {
            let spec = task.parse::<TaskId>()?.spec();
            let name = format!("{task}/data");
            progress.stage(&name);
            // The backend as a dataset records it (its name and what it says of its settings:
            // for the simulator the MuJoCo version, the scene files' and sound parameters'
            // hashes), so that another backend, or another simulated scene, collects anew and
            // every stage downstream follows; the version stands for the rest of aurl's code.
            // Describing a backend reads its configuration and never moves a robot.
            let backend = make_backend().with_context(|| format!("{task}: making a backend"))?;
            let described = serde_json::json!({
                "backend": backend.name(),
                "settings": backend.describe(&spec).with_context(|| format!("{task}: describing the backend"))?,
            });
            drop(backend);
            let key = (
                task,
                protocol.actions,
                protocol.repeats,
                protocol.collect_seed,
                protocol.test_actions,
                protocol.split_seed,
                env!("CARGO_PKG_VERSION"),
                described.to_string(),
            );
            let mut plan = Plan {
                spec: spec.clone(),
                actions: protocol.actions,
                repeats: protocol.repeats,
                seed: protocol.collect_seed,
                shard: Shard::WHOLE,
                jobs,
                command: String::new(),
                variation: None,
                frames: protocol.video_weights.as_ref().map(|_| VIDEO_FRAMES),
            };
            // Keyed by the frames only where the collection films, so that a protocol without
            // Pre. video keeps its stages' fingerprints.
            let key = match plan.frames {
                Some(frames) => serde_json::json!([key, frames]),
                None => serde_json::to_value(&key).expect("keys serialise"),
            };
            let dir = stages.dir(&name);
            plan.command = commands.collect(&plan, &dir);
            let hand = vec![
                plan.command.clone(),
                commands.split(&dir, protocol.test_actions, protocol.split_seed),
            ];
            let report = |done, total| progress.detail(&name, &format!("episode {done}/{total}"));
            let merging = stages.merging(&name);
            let stage = stages.run(&name, &key, &[], hand, |dir| {
                match merging {
                    Some(count) => {
                        let shards: Vec<PathBuf> = (0..count).map(|k| shard_dir(dir, k)).collect();
                        merge(&shards, dir, &plan.command)?;
                    }
                    None => {
                        collect(dir, &plan, make_backend, &report)?;
                    }
                }
                split(dir, protocol.test_actions, protocol.split_seed)?;
                Ok(())
            })?;
            // A scheduler's array task: its shard alone, which the stage merges.
            stages.run_shard(&stage, &[], |out, shard| {
                let shard_plan = Plan {
                    shard,
                    ..plan.clone()
                };
                let shard_plan = Plan {
                    command: commands.collect(&shard_plan, out),
                    ..shard_plan
                };
                collect(out, &shard_plan, make_backend, &report)?;
                Ok(())
            })?;
            progress.done();
            data.insert(task.clone(), stage);
        }

        Ok(data)
    }

    /// Pretraining: per task and seed each variant (and each method beyond the paper); `all`
    /// once per seed over every task.
    fn pretrain(&mut self, data: &BTreeMap<String, Stage>) -> Result<Pretrained> {
        let (protocol, device, jobs, commands) =
            (self.protocol, self.device, self.jobs, self.commands);
        let (stages, progress) = (&mut self.stages, &self.progress);
        // Pretraining: per task and seed each variant (and each method beyond the paper); `all`
        // once per seed over every task.
        let mut pretrained: Pretrained = BTreeMap::new();
        for &seed in &protocol.seeds {
            for (method, variant) in protocol.pretrainings() {
                let targets: Vec<Option<&String>> = if variant == Variant::All {
                    vec![None]
                } else {
                    protocol.tasks.iter().map(Some).collect()
                };
                for target in targets {
                    let (name, upstream): (String, Vec<&Stage>) = match target {
                        Some(task) => (
                            format!(
                                "{task}/pretrain-{}-s{seed}",
                                pretraining_name(method, variant)
                            ),
                            vec![&data[task]],
                        ),
                        None => (format!("all/pretrain-all-s{seed}"), data.values().collect()),
                    };
                    progress.stage(&name);
                    let datasets: Vec<PathBuf> = upstream.iter().map(|s| s.dir.clone()).collect();
                    let config = pretrain_config(protocol, datasets, method, variant, seed);
                    let key = (config.to_toml(), RESULTS_REVISION);
                    let commands = vec![commands.pretrain(&config, &stages.dir(&name))];
                    let stage = stages.run(&name, &key, &upstream, commands, |dir| {
                        let run_dir = RunDir::new(dir);
                        let mut run =
                            PretrainRun::open(run_dir.clone(), config.clone(), jobs, &|_, _| {})?;
                        let result = run.train(device, &mut |p| {
                            progress.detail(
                                &name,
                                &format!("step {}/{}, loss {:.4}", p.step, p.total_steps, p.loss),
                            );
                        });
                        plot_pretraining_curve(
                            &run_dir,
                            &format!("{} loss: {name}", method.label()),
                        )?;
                        result?;
                        Ok(())
                    })?;
                    progress.done();
                    let tasks_of: Vec<String> = match target {
                        Some(task) => vec![task.clone()],
                        None => protocol.tasks.clone(),
                    };
                    for task in tasks_of {
                        pretrained.insert((task, method, variant, seed), stage.clone());
                    }
                }
            }
        }

        Ok(pretrained)
    }

    /// Table 1: every row, task and seed; and the scaling points.
    fn evaluate(
        &mut self,
        data: &BTreeMap<String, Stage>,
        pretrained: &Pretrained,
    ) -> Result<Evaluations> {
        let (protocol, device, jobs, commands) =
            (self.protocol, self.device, self.jobs, self.commands);
        let (stages, progress) = (&mut self.stages, &self.progress);
        let rows = protocol.rows();
        // Table 1: every row, task and seed; and the scaling points.
        let mut evaluated: BTreeMap<(String, String, u64), Stage> = BTreeMap::new();
        let mut entries_1 = Vec::new();
        let mut scaling_points: ScalingPoints = BTreeMap::new();
        for task in &protocol.tasks {
            for &seed in &protocol.seeds {
                for &row in &rows {
                    let mut sizes: Vec<Option<usize>> = vec![None];
                    if row.scaled() {
                        sizes.extend(protocol.scaling_sizes.iter().map(|&n| Some(n)));
                    }
                    for size in sizes {
                        let suffix = size.map_or(String::new(), |n| format!("-n{n}"));
                        let name = format!("{task}/eval-{}{suffix}-s{seed}", row.slug());
                        progress.stage(&name);
                        let (config, upstream) =
                            eval_config(protocol, row, &data[task], pretrained, task, seed, size);
                        let key = (
                            toml::to_string(&config).expect("configurations serialise"),
                            RESULTS_REVISION,
                        );
                        let commands = vec![commands.evaluate(&config, &stages.dir(&name))];
                        let stage = stages.run(&name, &key, &upstream, commands, |dir| {
                            evaluate(
                                RunDir::new(dir),
                                &config,
                                jobs,
                                device,
                                &mut |epoch, loss| {
                                    progress
                                        .detail(&name, &format!("epoch {epoch}, loss {loss:.4}"));
                                },
                            )?;
                            if config.method.learns() {
                                plot_training_curve(
                                    &RunDir::new(dir),
                                    &format!("train loss: {name}"),
                                )?;
                            }
                            Ok(())
                        })?;
                        progress.done();
                        let file = stage.dir.join("predictions.csv");
                        let label = row.label();
                        match size {
                            None => {
                                entries_1.push(Entry {
                                    task: task.clone(),
                                    method: label.clone(),
                                    seed,
                                    file: file.clone(),
                                    rollout_method: None,
                                });
                                evaluated.insert((task.clone(), label, seed), stage);
                            }
                            Some(n) => scaling_points
                                .entry((task.clone(), label, n))
                                .or_default()
                                .push((seed, file)),
                        }
                    }
                }
            }
        }

        Ok(Evaluations {
            evaluated,
            entries: entries_1,
            scaling: scaling_points,
        })
    }

    /// The search, per task, its Table 1 entries added to `entries_1`.
    fn search<B, F>(
        &mut self,
        data: &BTreeMap<String, Stage>,
        make_backend: &F,
        entries_1: &mut Vec<Entry>,
    ) -> Result<BTreeMap<String, Stage>>
    where
        B: RobotBackend + Send,
        F: Fn() -> Result<B, B::Error>,
    {
        let (protocol, jobs, commands) = (self.protocol, self.jobs, self.commands);
        let (stages, progress) = (&mut self.stages, &self.progress);
        // The search, per task (seeded on its own: the same for every training seed).
        let mut searched: BTreeMap<String, Stage> = BTreeMap::new();
        for task in &protocol.tasks {
            let name = format!("{task}/search");
            progress.stage(&name);
            let key = (&protocol.search, env!("CARGO_PKG_VERSION"));
            let plan = SearchPlan {
                dataset: data[task].dir.clone(),
                out: stages.dir(&name),
                config: protocol.search.clone(),
                jobs,
            };
            let commands = vec![commands.search(&plan)];
            let report = |done, total| {
                progress.detail(&name, &format!("desired sound {done}/{total}"));
            };
            let merging = stages.merging(&name);
            let stage = stages.run(&name, &key, &[&data[task]], commands, |dir| {
                match merging {
                    Some(count) => {
                        let shards: Vec<PathBuf> = (0..count).map(|k| shard_dir(dir, k)).collect();
                        search_merge(&plan, &shards)?;
                    }
                    None => {
                        search(&plan, make_backend, &report)?;
                    }
                }
                Ok(())
            })?;
            stages.run_shard(&stage, &[&data[task]], |out, shard| {
                let plan = SearchPlan {
                    out: out.to_path_buf(),
                    ..plan.clone()
                };
                search_shard(&plan, shard, make_backend, &report)?;
                Ok(())
            })?;
            progress.done();
            // One entry: the search does not depend on the training seed, and repeating it would
            // pass its one figure off as a spread over seeds of zero.
            entries_1.push(Entry {
                task: task.clone(),
                method: label::SEARCH.into(),
                seed: protocol.seeds[0],
                file: stage.dir.join("predictions.csv"),
                rollout_method: None,
            });
            searched.insert(task.clone(), stage);
        }

        Ok(searched)
    }

    /// Table 2's rollouts, per task and seed: its entries.
    fn roll_out<B, F>(
        &mut self,
        data: &BTreeMap<String, Stage>,
        evaluations: &Evaluations,
        searched: &BTreeMap<String, Stage>,
        make_backend: &F,
    ) -> Result<Vec<Entry>>
    where
        B: RobotBackend + Send,
        F: Fn() -> Result<B, B::Error>,
    {
        let (protocol, jobs, commands) = (self.protocol, self.jobs, self.commands);
        let (stages, progress) = (&mut self.stages, &self.progress);
        let rows = protocol.rows();
        let evaluated = &evaluations.evaluated;
        // Table 2: per task and seed, the paper's methods and the search, rolled out.
        let mut entries_2 = Vec::new();
        for task in &protocol.tasks {
            for &seed in &protocol.seeds {
                let name = format!("{task}/rollouts-s{seed}");
                progress.stage(&name);
                let mut methods: Vec<(String, &Stage)> = rows
                    .iter()
                    .filter(|r| r.rolled_out())
                    .map(|r| {
                        let stage = &evaluated[&(task.clone(), r.label(), seed)];
                        (r.slug(), stage)
                    })
                    .collect();
                methods.push(("search".into(), &searched[task]));
                let mut upstream: Vec<&Stage> = methods.iter().map(|(_, s)| *s).collect();
                upstream.push(&data[task]);
                let key = (
                    protocol.rollout_seed,
                    methods.iter().map(|(m, _)| m.clone()).collect::<Vec<_>>(),
                    KEPT_SOUNDS,
                    // Its kept rollouts filmed, at the rollouts' video size and rate.
                    (VIDEO_SIZE, VIDEO_FPS),
                    env!("CARGO_PKG_VERSION"),
                );
                let plan = RolloutPlan {
                    dataset: data[task].dir.clone(),
                    out: stages.dir(&name),
                    seed: protocol.rollout_seed,
                    jobs,
                    keep_sounds: Some(KEPT_SOUNDS),
                    videos: true,
                };
                let files: Vec<(String, PathBuf)> = methods
                    .iter()
                    .map(|(m, s)| (m.clone(), s.dir.join("predictions.csv")))
                    .collect();
                let commands = vec![commands.rollout(&plan, &files)];
                // Every method's actions, and the truth's, from the predictions they read.
                let actions = || -> Result<Vec<MethodActions>> {
                    let mut actions = Vec::new();
                    let mut truth = None;
                    for (method, file) in &files {
                        let p = predictions::read(file)?;
                        actions.push(MethodActions::predicted(method, &p));
                        truth.get_or_insert_with(|| MethodActions::truth(&p));
                    }
                    actions.extend(truth);
                    Ok(actions)
                };
                let report = |done, total| {
                    progress.detail(&name, &format!("rollout {done}/{total}"));
                };
                let merging = stages.merging(&name);
                let stage = stages.run(&name, &key, &upstream, commands, |dir| {
                    match merging {
                        Some(count) => {
                            let shards: Vec<PathBuf> =
                                (0..count).map(|k| shard_dir(dir, k)).collect();
                            rollouts_merge(&plan, &actions()?, &shards)?;
                        }
                        None => {
                            rollouts(&plan, &actions()?, make_backend, &report)?;
                        }
                    }
                    Ok(())
                })?;
                stages.run_shard(&stage, &upstream, |out, shard| {
                    let plan = RolloutPlan {
                        out: out.to_path_buf(),
                        ..plan.clone()
                    };
                    rollouts_shard(&plan, &actions()?, shard, make_backend, &report)?;
                    Ok(())
                })?;
                progress.done();
                let file = stage.dir.join("rollouts.csv");
                for r in rows.iter().filter(|r| r.rolled_out()) {
                    entries_2.push(Entry {
                        task: task.clone(),
                        method: r.label(),
                        seed,
                        file: file.clone(),
                        rollout_method: Some(r.slug()),
                    });
                }
                // The search's actions and the truth do not depend on the training seed: one
                // entry each, from the first seed's rollouts.
                if seed == protocol.seeds[0] {
                    entries_2.push(Entry {
                        task: task.clone(),
                        method: label::SEARCH.into(),
                        seed,
                        file: file.clone(),
                        rollout_method: Some("search".into()),
                    });
                    entries_2.push(Entry {
                        task: task.clone(),
                        method: label::TRUTH.into(),
                        seed,
                        file,
                        rollout_method: Some(aurl_learn::eval::rollout::TRUTH.into()),
                    });
                }
            }
        }
        Ok(entries_2)
    }

    /// The tables and the scaling figure, recomputed from the rows every time (cheap), and
    /// what the report reads.
    fn tables(
        &self,
        root: &Path,
        data: &BTreeMap<String, Stage>,
        pretrained: &Pretrained,
        evaluations: &Evaluations,
        entries_2: Vec<Entry>,
    ) -> Result<Outcome> {
        let (protocol, stages) = (self.protocol, &self.stages);
        let (evaluated, entries_1, scaling_points) = (
            &evaluations.evaluated,
            &evaluations.entries,
            &evaluations.scaling,
        );

        // Tables, the scaling figure: recomputed from the rows every time (cheap).
        let table_1 = table_1(entries_1)?;
        let table_2 = table_2(&entries_2)?;
        let tables = root.join("tables");
        std::fs::create_dir_all(&tables)?;
        // What each table was computed from, so that other code can recompute it
        // (`scripts/check_tables.py`).
        let entries = serde_json::json!({ "table_1": entries_1, "table_2": entries_2 });
        aurl_gym::write_atomic(
            &tables.join("entries.json"),
            serde_json::to_string_pretty(&entries)
                .expect("entries serialise")
                .as_bytes(),
        )?;
        for (name, t, unit) in [
            ("table-1", &table_1, "test MSE (normalised)"),
            ("table-2", &table_2, "normalised distance (0: a repeat)"),
        ] {
            aurl_gym::write_atomic(&tables.join(format!("{name}.csv")), t.to_csv().as_bytes())?;
            aurl_gym::write_atomic(
                &tables.join(format!("{name}.md")),
                t.to_markdown().as_bytes(),
            )?;
            crate::plot::plot_table(&tables.join(format!("{name}.png")), t, unit)?;
        }
        let scaling = scaling_figures(protocol, &tables, &table_1, scaling_points, data)?;

        let mut runs: BTreeMap<String, BTreeMap<String, PathBuf>> = BTreeMap::new();
        let first = protocol.seeds[0];
        for ((task, label, seed), stage) in evaluated {
            if *seed == first {
                runs.entry(task.clone())
                    .or_default()
                    .insert(label.clone(), stage.dir.clone());
            }
        }
        for ((task, method, variant, seed), stage) in pretrained {
            if *seed == first {
                runs.entry(task.clone()).or_default().insert(
                    format!("pretrain-{}", pretraining_name(*method, *variant)),
                    stage.dir.clone(),
                );
            }
        }
        Ok(Outcome {
            protocol: protocol.clone(),
            root: root.to_path_buf(),
            table_1,
            table_2,
            scaling,
            datasets: data
                .iter()
                .map(|(t, s)| (t.clone(), s.dir.clone()))
                .collect(),
            runs,
            stages: stages.log.clone(),
        })
    }
}

/// The pretraining of `method` and `variant` at `seed` on `datasets`, at the protocol's
/// settings.
fn pretrain_config(
    protocol: &Protocol,
    datasets: Vec<PathBuf>,
    method: SslMethod,
    variant: Variant,
    seed: u64,
) -> PretrainConfig {
    let mut config = PretrainConfig::paper(datasets, variant);
    config.method = method;
    config.seed = seed;
    config.data.preset = protocol.preset.clone();
    config.model.width = protocol.width;
    config.optim.epochs = protocol.pretrain_epochs;
    config.optim.batch = protocol.pretrain_batch;
    config.optim.warmup_epochs = protocol.warmup_epochs;
    config
}

/// The pretrainings' stage names by method and variant: BYOL's by variant alone, as the paper
/// names them; another method's by both.
fn pretraining_name(method: SslMethod, variant: Variant) -> String {
    match method {
        SslMethod::Byol => variant_name(variant).to_string(),
        other => format!("{}-{}", other.name(), variant_name(variant)),
    }
}

/// The pretraining stages by task, method, variant and seed.
type Pretrained = BTreeMap<(String, SslMethod, Variant, u64), Stage>;

fn variant_name(v: Variant) -> &'static str {
    match v {
        Variant::Aurl => "aurl",
        Variant::Act => "act",
        Variant::Aa => "aa",
        Variant::All => "all",
    }
}

/// The evaluation of `row` on `task` at `seed` (on `size` train actions, or all), and the
/// stages it reads.
fn eval_config<'a>(
    protocol: &Protocol,
    row: Row,
    data: &'a Stage,
    pretrained: &'a Pretrained,
    task: &str,
    seed: u64,
    size: Option<usize>,
) -> (EvalConfig, Vec<&'a Stage>) {
    let run = row
        .pretrained()
        .map(|(ssl, variant)| &pretrained[&(task.to_string(), ssl, variant, seed)]);
    let method = match row {
        Row::Random => Method::Random,
        Row::Oracle => Method::Oracle,
        Row::Sup => Method::Supervised,
        Row::SupAug => Method::SupAug,
        Row::PreAudio => Method::PreAudio,
        Row::PreVideo => Method::PreVideo,
        Row::Aurl(_) | Row::Beyond(_) => Method::Probe,
    };
    let (epochs, batch, lr) = match method {
        Method::Probe | Method::PreVideo | Method::PreAudio => (
            protocol.probe_epochs,
            protocol.probe_batch,
            protocol.probe_lr,
        ),
        _ => (
            protocol.supervised_epochs,
            protocol.supervised_batch,
            protocol.supervised_lr,
        ),
    };
    let mut config = EvalConfig::paper(method, data.dir.clone(), epochs);
    config.preset = protocol.preset.clone();
    config.pretrained = run.map(|s| s.dir.clone());
    // The baselines train no encoder: their width stays the default their command keeps.
    if method.on_the_encoder() {
        config.width = protocol.width;
    }
    config.weights = match method {
        Method::PreVideo => protocol.video_weights.clone(),
        Method::PreAudio => protocol.audio_weights.clone(),
        _ => None,
    };
    // A data-scaling point may hold fewer clips than a batch: the batch is then all of them.
    config.batch = match size {
        Some(n) => batch.min(n * protocol.repeats),
        None => batch,
    };
    config.lr = lr;
    config.seed = seed;
    config.crop_size = CropSize::SameSize;
    config.train_actions = size;
    let mut upstream = vec![data];
    upstream.extend(run);
    (config, upstream)
}

/// The data-scaling evaluations' predictions: by (task, method label, train actions), each
/// seed's file.
type ScalingPoints = BTreeMap<(String, String, usize), Vec<(u64, PathBuf)>>;

/// Per task the data-scaling figure (PNG and CSV): AuRL, Sup and Sup+Aug's test MSE against
/// the unique training actions, the whole train split's point from Table 1.
fn scaling_figures(
    protocol: &Protocol,
    tables: &Path,
    table_1: &Table,
    points: &ScalingPoints,
    data: &BTreeMap<String, Stage>,
) -> Result<BTreeMap<String, Vec<ScalingSeries>>> {
    let mut figures = BTreeMap::new();
    let mut csv = String::from("task,method,train_actions,mean,std,seeds\n");
    for task in &protocol.tasks {
        let layout = aurl_learn::dataset::Layout::new(&data[task].dir);
        let whole = aurl_learn::dataset::read_split(&layout)?
            .train_actions
            .len();
        let mut series = Vec::new();
        for label in [label::AURL, label::SUP, label::SUP_AUG] {
            let mut line = Vec::new();
            for &n in &protocol.scaling_sizes {
                let Some(files) = points.get(&(task.clone(), label.to_string(), n)) else {
                    continue;
                };
                let entries: Vec<Entry> = files
                    .iter()
                    .map(|(seed, file)| Entry {
                        task: task.clone(),
                        method: label.into(),
                        seed: *seed,
                        file: file.clone(),
                        rollout_method: None,
                    })
                    .collect();
                let cell = table_1_cell(&entries, label, task)?;
                line.push((n as f64, cell.0, cell.1));
            }
            if let Some(c) = table_1.cells.get(label).and_then(|r| r.get(task)) {
                line.push((whole as f64, c.mean, c.std.unwrap_or(0.0)));
            }
            for &(n, m, s) in &line {
                csv.push_str(&format!(
                    "{task},{label},{n},{m},{s},{}\n",
                    protocol.seeds.len()
                ));
            }
            series.push(ScalingSeries {
                label: label.into(),
                points: line,
            });
        }
        plot_scaling(
            &tables.join(format!("scaling-{task}.png")),
            &format!("{task}: test MSE against unique training actions (mean ± std over seeds)"),
            &series,
        )?;
        figures.insert(task.clone(), series);
    }
    aurl_gym::write_atomic(&tables.join("scaling.csv"), csv.as_bytes())?;
    Ok(figures)
}

/// The mean and spread over seeds of one label's Table 1 entries on one task.
fn table_1_cell(entries: &[Entry], label: &str, task: &str) -> Result<(f64, f64)> {
    let t = table_1(entries)?;
    let c = &t.cells[label][task];
    Ok((c.mean, c.std.unwrap_or(0.0)))
}
