pub mod backend;
pub mod benchmark;
pub mod calibrate;
pub mod collect;
pub mod command_line;
pub mod dataset;
pub mod demo;
pub mod device;
pub mod evaluate;
pub mod features;
pub mod gap;
pub mod listen;
pub mod model;
pub mod predict;
pub mod pretrain;
pub mod progress;
pub mod reproduce;
pub mod robot;
pub mod rollout;
pub mod search;
pub mod sim;
pub mod tasks;
pub mod twin;

use anyhow::{Context, Result, bail};
use aurl_gym::{TaskId, TaskSpec};
use aurl_sim::{Assets, SimConfig};
use clap::Args;
use rand::SeedableRng;
use std::path::PathBuf;

/// Which episode to simulate: shared by `aurl sim` and `aurl listen`.
#[derive(Args)]
pub struct EpisodeArgs {
    /// Task name or alias (see `aurl tasks`).
    #[arg(long)]
    pub task: String,
    /// The action vector, comma-separated, in the order `aurl tasks` lists.
    #[arg(long, conflicts_with = "random", allow_hyphen_values = true)]
    pub action: Option<String>,
    /// Draw the action uniformly from the task's action space (seeded by --seed).
    #[arg(long)]
    pub random: bool,
    /// Seed of the episode (initial state of loose parts, controller timing, sound).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Read the robot, tool, cell and sound descriptions from this copy of assets/ur10_urdf.
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// Sound parameters that differ from the task's files (a sound override).
    #[arg(long)]
    pub sound: Option<PathBuf>,
    /// The physics engine: MuJoCo, or the same scene on rapier3d.
    #[arg(long, value_enum, default_value_t = Engine::Sim)]
    pub backend: Engine,
    /// Draw the parameters this randomisation file names, as `aurl collect --randomize` draws
    /// them for an episode of this seed: with a row's seed, that episode again.
    #[arg(long)]
    pub randomize: Option<PathBuf>,
}

/// A simulator backend, named as `aurl collect --backend` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// MuJoCo.
    #[value(alias = "mujoco")]
    Sim,
    /// rapier3d.
    Rapier,
}

/// `--video`: the episode filmed by the cell's third-person camera, as an animated WebP.
#[derive(clap::Args)]
pub struct VideoArgs {
    /// Write the episode as a video from the cell's third-person camera (animated WebP, which
    /// browsers play; the sound is the WAV's, since WebP carries none).
    #[arg(long, value_name = "FILE.webp")]
    pub video: Option<PathBuf>,
    /// The video's frame size, WIDTHxHEIGHT (at most the cells' offscreen buffer, 640x480).
    #[arg(long, default_value = "320x240", value_parser = parse_size, requires = "video")]
    pub video_size: (u32, u32),
    /// The video's frames a second.
    #[arg(long, default_value_t = 25.0, requires = "video")]
    pub fps: f64,
}

impl VideoArgs {
    /// The frames `--video` asks of a clip of `spec`, if it asks.
    pub fn request(&self, spec: &TaskSpec) -> Result<Option<aurl_gym::FrameRequest>> {
        if self.video.is_none() {
            return Ok(None);
        }
        let (w, h) = self.video_size;
        Ok(Some(aurl_gym::FrameRequest::video(
            w,
            h,
            self.fps,
            spec.clip_seconds,
        )?))
    }

    /// Writes the episode's frames where `--video` says, and says so.
    pub fn write(&self, episode: &aurl_gym::Episode) -> Result<()> {
        if let Some(path) = &self.video {
            let frames = episode
                .frames
                .as_ref()
                .context("the backend returned no frames")?;
            aurl_learn::video::write_webp(path, frames)?;
            println!(
                "  wrote {} ({} frames of {}x{})",
                path.display(),
                frames.rgb.len(),
                frames.width,
                frames.height
            );
        }
        Ok(())
    }
}

/// `WIDTHxHEIGHT`.
pub(crate) fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text
        .split_once('x')
        .ok_or_else(|| format!("{text:?}: expected WIDTHxHEIGHT, e.g. 320x240"))?;
    let side = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| format!("{text:?}: {v:?} is not a whole number of pixels"))
    };
    Ok((side(w)?, side(h)?))
}

impl EpisodeArgs {
    /// Runs the episode on the engine `--backend` names, filmed as `video` asks.
    pub fn simulate(
        &self,
        video: &VideoArgs,
    ) -> Result<(TaskSpec, aurl_gym::Episode, sim::EpisodeReport)> {
        let (spec, action, config) = self.resolve()?;
        let film = video.request(&spec)?;
        let film = film.as_ref();
        let strikes = aurl_sound::StrikeBodies::of(&config.assets, spec.id)?;
        let variation = self
            .randomize
            .as_deref()
            .map(aurl_gym::Variation::read)
            .transpose()?
            .map(|v| {
                let draws = v.draw(self.seed);
                (v, draws)
            });
        let (episode, mut report) = match self.backend {
            Engine::Sim => {
                let mut backend = aurl_sim::SimBackend::new(config);
                vary(&mut backend, &spec, variation.as_ref())?;
                aurl_gym::RobotBackend::film(&mut backend, film).context("--video")?;
                sim::simulate(&mut backend, &spec, &action, self.seed, &strikes)?
            }
            Engine::Rapier => {
                let mut backend =
                    aurl_sim_rapier::RapierBackend::new(aurl_sim_rapier::RapierConfig {
                        assets: config.assets,
                        sound_override: config.sound_override,
                        ..Default::default()
                    });
                vary(&mut backend, &spec, variation.as_ref())?;
                aurl_gym::RobotBackend::film(&mut backend, film).context("--video")?;
                sim::simulate(&mut backend, &spec, &action, self.seed, &strikes)?
            }
        };
        report.variation = variation.map(|(_, draws)| draws);
        Ok((spec, episode, report))
    }

    /// The task, the action and the simulator's configuration.
    pub fn resolve(&self) -> Result<(TaskSpec, Vec<f64>, SimConfig)> {
        let spec = parse_task(&self.task)?;
        let action = match (&self.action, self.random) {
            (Some(text), _) => parse_action(&spec, text)?,
            (None, true) => {
                spec.sample_action(&mut rand_chacha::ChaCha8Rng::seed_from_u64(self.seed))
            }
            (None, false) => bail!("give --action a,b,... or --random"),
        };
        let mut config = SimConfig::default();
        if let Some(dir) = &self.assets {
            config.assets = Assets::Dir(dir.clone());
        }
        config.sound_override = backend::read_sound_override(self.sound.as_deref())?;
        Ok((spec, action, config))
    }
}

/// Puts `variation`'s draws in force on `backend`, where there are any.
fn vary<B: aurl_gym::RobotBackend>(
    backend: &mut B,
    spec: &TaskSpec,
    variation: Option<&(aurl_gym::Variation, aurl_gym::Draws)>,
) -> Result<()> {
    if let Some((variation, draws)) = variation {
        backend
            .vary(spec, variation, draws)
            .context("--randomize")?;
    }
    Ok(())
}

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
