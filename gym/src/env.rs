//! Gymnasium's environment shape over any [`RobotBackend`].
//!
//! Every AuRL episode is one action: `reset` brings the robot home, `step(action)` executes the
//! action's motion primitive, records it and terminates. Learning code and users drive the
//! simulator and the real robot alike through this.

use crate::backend::{BackendFailure, RobotBackend};
use crate::episode::{Audio, Episode};
use crate::primitive::trajectory;
use crate::robot::JointVector;
use crate::space::{Space, SpaceError};
use crate::task::TaskSpec;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use thiserror::Error;

/// Extra information, as gymnasium's `info` dict.
pub type Info = BTreeMap<String, serde_json::Value>;

/// What the agent observes: the arm's pose and the microphones' audio of the last episode
/// (empty after a reset, `None` where the backend makes no sound).
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    pub joint_positions: JointVector,
    pub audio: Option<Audio>,
}

/// Gymnasium's step result.
#[derive(Clone, Debug, PartialEq)]
pub struct Step<O> {
    pub obs: O,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: Info,
}

/// The observation space: per microphone, audio samples in [-1, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct ObservationSpace {
    pub channels: usize,
    pub sample_rate: u32,
    pub max_samples: usize,
    pub low: f32,
    pub high: f32,
}

#[derive(Debug, Error)]
pub enum EnvError {
    #[error(transparent)]
    Action(#[from] SpaceError),
    #[error("step() called before reset() or after the episode terminated")]
    NeedsReset,
    /// The backend failed; `fault` says whether the robot stopped, and why.
    #[error("backend: {source}")]
    Backend {
        fault: Option<crate::ur::Fault>,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// Gymnasium's `Env`.
pub trait Env {
    type Obs;

    fn action_space(&self) -> &Space;
    fn observation_space(&self) -> &ObservationSpace;
    /// Resets; with `None` the next seed comes from the environment's own seeded stream.
    fn reset(&mut self, seed: Option<u64>) -> Result<(Self::Obs, Info), EnvError>;
    fn step(&mut self, action: &[f64]) -> Result<Step<Self::Obs>, EnvError>;
}

/// A reward computed from the recorded episode (for example, minus the audio distance to a
/// desired sound). The default reward is 0.
pub type RewardFn = Box<dyn FnMut(&Episode) -> f64 + Send>;

/// One AuRL task on one backend.
pub struct TaskEnv<B: RobotBackend> {
    spec: TaskSpec,
    backend: B,
    observation_space: ObservationSpace,
    seeds: rand_chacha::ChaCha8Rng,
    current_seed: Option<u64>,
    last_episode: Option<Episode>,
    reward: Option<RewardFn>,
}

/// The simulator's audio sample rate, Hz (a real backend's is its sound card's:
/// [`RobotBackend::sample_rate`]).
pub const SAMPLE_RATE: u32 = 44_100;

impl<B: RobotBackend> TaskEnv<B> {
    /// `seed` starts the stream of episode seeds used when `reset` is given none.
    pub fn new(spec: TaskSpec, backend: B, seed: u64) -> Self {
        let rate = backend.sample_rate();
        let observation_space = ObservationSpace {
            channels: spec.channels(),
            sample_rate: rate,
            max_samples: (spec.clip_seconds * f64::from(rate)).round() as usize,
            low: -1.0,
            high: 1.0,
        };
        Self {
            spec,
            backend,
            observation_space,
            seeds: rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            current_seed: None,
            last_episode: None,
            reward: None,
        }
    }

    pub fn with_reward(mut self, reward: RewardFn) -> Self {
        self.reward = Some(reward);
        self
    }

    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    pub fn backend(&self) -> &B {
        &self.backend
    }

    pub fn backend_mut(&mut self) -> &mut B {
        &mut self.backend
    }

    /// The full record of the last step, with the joint log and contact events.
    pub fn last_episode(&self) -> Option<&Episode> {
        self.last_episode.as_ref()
    }

    pub fn into_backend(self) -> B {
        self.backend
    }
}

/// The backend's error, after stopping the arm (whatever failed, nothing keeps moving); a failed
/// stop is logged, the first error is the one reported.
fn stopped_after<B: RobotBackend>(backend: &mut B, what: &str, e: B::Error) -> EnvError {
    backend.stop_after_failure(what);
    EnvError::Backend {
        fault: e.fault().cloned(),
        source: Box::new(e),
    }
}

impl<B: RobotBackend> Env for TaskEnv<B> {
    type Obs = Observation;

    fn action_space(&self) -> &Space {
        &self.spec.action_space
    }

    fn observation_space(&self) -> &ObservationSpace {
        &self.observation_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Observation, Info), EnvError> {
        let seed = seed.unwrap_or_else(|| self.seeds.next_u64());
        if let Err(e) = self.backend.reset(&self.spec, seed) {
            return Err(stopped_after(&mut self.backend, "a reset", e));
        }
        self.current_seed = Some(seed);
        let mut info = Info::new();
        info.insert("seed".into(), seed.into());
        info.insert("task".into(), self.spec.name.into());
        let audio = Audio {
            sample_rate: self.observation_space.sample_rate,
            channel_names: self
                .spec
                .microphones
                .iter()
                .map(|m| m.to_string())
                .collect(),
            channels: vec![Vec::new(); self.spec.channels()],
        };
        Ok((
            Observation {
                joint_positions: self.spec.home,
                audio: Some(audio),
            },
            info,
        ))
    }

    fn step(&mut self, action: &[f64]) -> Result<Step<Observation>, EnvError> {
        let seed = self.current_seed.ok_or(EnvError::NeedsReset)?;
        let trajectory = trajectory(&self.spec, action)?;
        let episode = match self.backend.execute(&trajectory) {
            Ok(episode) => episode,
            Err(e) => return Err(stopped_after(&mut self.backend, "an execute", e)),
        };
        self.current_seed = None;
        let reward = self.reward.as_mut().map_or(0.0, |f| f(&episode));
        let mut info = Info::new();
        info.insert("seed".into(), seed.into());
        info.insert("program_end_s".into(), episode.timing.program_end.into());
        if let Some(contacts) = &episode.contacts {
            info.insert("impacts".into(), contacts.impacts.len().into());
            if let Some(first) = contacts.impacts.first() {
                info.insert("first_impact_s".into(), first.onset.into());
            }
        }
        let q = episode
            .joints
            .samples
            .last()
            .map_or(self.spec.home, |s| s.q);
        let obs = Observation {
            joint_positions: q,
            audio: episode.audio.clone(),
        };
        self.last_episode = Some(episode);
        Ok(Step {
            obs,
            reward,
            terminated: true,
            truncated: false,
            info,
        })
    }
}
