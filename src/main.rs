//! `aurl`: the command line of the auditory robot-learning testbed. Each subcommand is a thin
//! layer over the crates, in a file of its own under `cli/`.

mod cli;
mod fatal_signal;
mod twin;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "aurl",
    version,
    about = "Auditory robot learning: a simulated UR10 with contact microphones, the AuRL tasks, collection, training and evaluation"
)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The whole pipeline on embedded defaults, in minutes on a CPU: collection, BYOL, the probe
    /// and the baselines over three seeds, the search, the rollouts and the report.
    Demo(cli::demo::DemoArgs),
    /// Lists the five tasks with their action spaces, microphones and clip lengths.
    Tasks(cli::tasks::TasksArgs),
    /// Simulates one episode and reports the motion, its contact events and its sound.
    Sim(cli::sim::SimArgs),
    /// Simulates one episode and writes what its microphones recorded to a WAV file (and a PNG
    /// of each channel's waveform and spectrogram).
    Listen(cli::listen::ListenArgs),
    /// Collects a dataset in simulation: unique actions x repeats, resumable, in parallel.
    Collect(cli::collect::CollectArgs),
    /// Works on dataset directories (verify, split, merge, import-aurl).
    Dataset(cli::dataset::DatasetArgs),
    /// Computes a dataset's mel features by a preset into a cache beside it (reused while the
    /// dataset and preset are unchanged), with per-channel statistics.
    Features(cli::features::FeaturesArgs),
    /// How far two datasets of one task sound apart (a simulator's and a robot's, say): per
    /// clip, per pair of the same action, and on each side's scale of repeats.
    Gap(cli::gap::GapArgs),
    /// Fits sound parameters to a dataset's recordings (a robot's) by a derivative-free
    /// search, into a sound override that collect, listen and twin take (`--sound FILE`).
    Calibrate(cli::calibrate::CalibrateArgs),
    /// The real UR10: `check` reads the controller's state and moves nothing.
    Robot(cli::robot::RobotArgs),
    /// The learning side's networks: `summary` lists their layers, shapes and parameters.
    Model(cli::model::ModelArgs),
    /// BYOL self-supervised pretraining of the encoder on a task's sound (or every task's),
    /// into a run directory that the same command resumes.
    Pretrain(cli::pretrain::PretrainArgs),
    /// A linear probe on a pretrained encoder's frozen latent (or `--finetune` the encoder, or
    /// `--random-encoder`), scored on the task's test split.
    Probe(cli::evaluate::ProbeArgs),
    /// The encoder and a linear head trained from scratch on the train split (Sup; `--augment`:
    /// Sup+Aug), scored on the test split.
    Supervised(cli::evaluate::SupervisedArgs),
    /// Table 1's Random and Oracle rows on a task's test split.
    Baseline(cli::evaluate::BaselineArgs),
    /// The action a trained model hears in a recording, as JSON.
    Predict(cli::predict::PredictArgs),
    /// Table 2's rollouts: each method's predicted actions executed and recorded, the sound's
    /// distance to the desired recording on the scale of repeats.
    Rollout(cli::rollout::RolloutArgs),
    /// Beyond the paper: for each test recording, the simulated action whose sound comes
    /// closest (cross-entropy method), an upper bound for Tables 1 and 2.
    Search(cli::search::SearchArgs),
    /// The paper's whole protocol at the demo's or the paper's scale: every stage cached,
    /// Tables 1 and 2, the data-scaling figure and the report.
    Reproduce(cli::reproduce::ReproduceArgs),
    /// Times BYOL pretraining steps on a device (`--device`): samples/s, peak memory, and one
    /// task's paper-scale pretraining projected from them.
    Benchmark(cli::benchmark::BenchmarkArgs),
    /// An emulated UR10 controller backed by the simulator, on this machine's controller ports:
    /// RTDE, programs, the dashboard and a sound card, with faults to inject.
    Twin(cli::twin::TwinArgs),
}

fn main() -> Result<()> {
    // Rust ignores SIGPIPE, so `aurl ... | head` would end in a "Broken pipe" panic; a command
    // line tool should end quietly instead, as the default disposition does.
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    fatal_signal::report();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    // Before any thread can use MuJoCo: its message handler is one global.
    aurl_sim::scene::route_mujoco_logs();
    match Args::parse().command {
        Command::Demo(args) => cli::demo::run(args),
        Command::Tasks(args) => cli::tasks::run(args),
        Command::Sim(args) => cli::sim::run(args),
        Command::Listen(args) => cli::listen::run(args),
        Command::Collect(args) => cli::collect::run(args),
        Command::Dataset(args) => cli::dataset::run(args),
        Command::Features(args) => cli::features::run(args),
        Command::Gap(args) => cli::gap::run(args),
        Command::Calibrate(args) => cli::calibrate::run(args),
        Command::Robot(args) => cli::robot::run(args),
        Command::Model(args) => cli::model::run(args),
        Command::Twin(args) => cli::twin::run(args),
        Command::Pretrain(args) => cli::pretrain::run(args),
        Command::Probe(args) => cli::evaluate::probe(args),
        Command::Supervised(args) => cli::evaluate::supervised(args),
        Command::Baseline(args) => cli::evaluate::baseline(args),
        Command::Predict(args) => cli::predict::run(args),
        Command::Rollout(args) => cli::rollout::run(args),
        Command::Search(args) => cli::search::run(args),
        Command::Reproduce(args) => cli::reproduce::run(args),
        Command::Benchmark(args) => cli::benchmark::run(args),
    }
}
