//! The flags that choose what executes a trajectory, shared by every command that executes one
//! (`aurl collect` now, the rollouts next), so that the commands users know run on the robot.

use anyhow::{Context, Result, bail};
use aurl_gym::TaskSpec;
use aurl_real::backend::{AudioInput, RealConfig};
use aurl_real::collision::CellCollision;
use aurl_real::emulator::SOUND_CARD_PORT;
use aurl_sim::Assets;
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BackendKind {
    /// The MuJoCo simulator.
    #[value(alias = "mujoco")]
    Sim,
    /// The same scenes on rapier3d, a second physics engine.
    Rapier,
    /// A UR10 (or `aurl twin`) over RTDE, its microphones through a sound card.
    Ur10,
}

#[derive(Args, Clone, Debug)]
pub struct BackendArgs {
    /// What executes the trajectories.
    #[arg(long, value_enum, default_value_t = BackendKind::Sim)]
    pub backend: BackendKind,
    /// The controller's address (ur10).
    #[arg(long, required_if_eq("backend", "ur10"))]
    pub host: Option<String>,
    /// RTDE's port (ur10).
    #[arg(long, default_value_t = aurl_real::rtde::RTDE_PORT)]
    pub rtde_port: u16,
    /// The secondary interface's port, where programs go (ur10).
    #[arg(long, default_value_t = aurl_real::secondary::SECONDARY_PORT)]
    pub secondary_port: u16,
    /// The dashboard server's port (ur10).
    #[arg(long, default_value_t = aurl_real::dashboard::DASHBOARD_PORT)]
    pub dashboard_port: u16,
    /// The microphones (ur10): `twin[:PORT]` (the emulated controller's sound card on --host),
    /// `file:PATH` (a WAV played as a sound card), or a sound card's name (needs aurl built
    /// with `--features cpal`).
    #[arg(long, default_value = "twin")]
    pub audio: String,
    /// Seconds the arm rests at home after each reset before the episode (ur10; default: the
    /// task's, the authors' 3 s, which lets what hangs from the tool come to rest).
    #[arg(long)]
    pub settle_s: Option<f64>,
    /// How often the controller's watchdog must hear from aurl, or it stops the arm, Hz (ur10).
    #[arg(long, default_value_t = 10.0)]
    pub watchdog_hz: f64,
    /// The longest RTDE may go without a package during a program before aurl counts the link
    /// as lost and stops the arm, ms (ur10).
    #[arg(long, default_value_t = 100.0)]
    pub link_timeout_ms: f64,
    /// A box the flange must stay inside, in the controller's base frame (as the pendant shows
    /// TCP positions): XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX in m (ur10).
    #[arg(long, allow_hyphen_values = true)]
    pub workspace: Option<String>,
    /// The clearance the arm and the tool's rigid parts keep from the cell, m (ur10).
    #[arg(long, default_value_t = 0.02)]
    pub clearance_m: f64,
    /// Read the robot, tool, cell and sound descriptions from this copy of assets/ur10_urdf.
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// Sound parameters that differ from the task's files: a sound override (`aurl
    /// calibrate`'s, say; "Sim to real" in the README). Simulators only.
    #[arg(long)]
    pub sound: Option<PathBuf>,
}

impl BackendArgs {
    /// The parallel episodes `--jobs` asks for: a robot runs one at a time; the simulator
    /// one per core by default.
    pub fn jobs(&self, asked: Option<usize>) -> anyhow::Result<usize> {
        match (asked, self.backend) {
            (Some(j), BackendKind::Ur10) if j != 1 => {
                anyhow::bail!("--jobs {j}: a robot runs one episode at a time")
            }
            (Some(0), _) => anyhow::bail!("--jobs 0: at least one"),
            (Some(j), _) => Ok(j),
            (None, BackendKind::Ur10) => Ok(1),
            (None, BackendKind::Sim | BackendKind::Rapier) => {
                Ok(std::thread::available_parallelism().map_or(1, |n| n.get()))
            }
        }
    }

    pub fn assets(&self) -> Assets {
        self.assets.clone().map_or(Assets::Embedded, Assets::Dir)
    }

    /// MuJoCo's configuration for collecting: the assets and sound override asked for, contact
    /// samples not kept.
    pub fn sim_config(&self) -> Result<aurl_sim::SimConfig> {
        Ok(aurl_sim::SimConfig {
            keep_contact_samples: false,
            assets: self.assets(),
            sound_override: self.sound_override()?,
            ..aurl_sim::SimConfig::default()
        })
    }

    /// rapier's, likewise.
    pub fn rapier_config(&self) -> Result<aurl_sim_rapier::RapierConfig> {
        Ok(aurl_sim_rapier::RapierConfig {
            keep_contact_samples: false,
            assets: self.assets(),
            sound_override: self.sound_override()?,
            ..aurl_sim_rapier::RapierConfig::default()
        })
    }

    /// The `--sound` override, read (`real_config` refuses one for a robot).
    pub fn sound_override(&self) -> Result<Option<aurl_sound::SoundOverride>> {
        read_sound_override(self.sound.as_deref())
    }

    /// The real backend's configuration for `task`: its ports, sound card, and the collision
    /// model of the robot, the task's tool and its cell from the same files the simulator
    /// reads.
    pub fn real_config(&self, task: &TaskSpec) -> Result<RealConfig> {
        let Some(host) = &self.host else {
            bail!("--backend ur10 needs --host");
        };
        if self.sound.is_some() {
            bail!("--sound: a robot's sound is its own; the override is for the simulators");
        }
        if let Some(s) = self.settle_s
            && !(s.is_finite() && (0.0..=60.0).contains(&s))
        {
            bail!("--settle-s {s}: between 0 and 60 s");
        }
        if !(self.clearance_m.is_finite() && (0.0..=0.5).contains(&self.clearance_m)) {
            bail!("--clearance-m {}: between 0 and 0.5 m", self.clearance_m);
        }
        if !(self.watchdog_hz.is_finite() && (0.5..=500.0).contains(&self.watchdog_hz)) {
            bail!("--watchdog-hz {}: between 0.5 and 500 Hz", self.watchdog_hz);
        }
        if !(self.link_timeout_ms.is_finite() && (10.0..=10_000.0).contains(&self.link_timeout_ms))
        {
            bail!(
                "--link-timeout-ms {}: between 10 and 10000 ms",
                self.link_timeout_ms
            );
        }
        let collision = collision_model(&self.assets(), task, self.clearance_m)?;
        let mut config = RealConfig::standard(host, parse_audio(&self.audio)?, collision);
        config.watchdog.frequency_hz = self.watchdog_hz;
        config.link_timeout_s = self.link_timeout_ms / 1e3;
        config.rtde_port = self.rtde_port;
        config.secondary_port = self.secondary_port;
        config.dashboard_port = self.dashboard_port;
        config.settle_s = self.settle_s;
        config.workspace = self.workspace.as_deref().map(parse_workspace).transpose()?;
        config.timeout = Duration::from_secs(2);
        Ok(config)
    }
}

/// Reads a `--sound FILE` override, if one is given.
pub fn read_sound_override(path: Option<&Path>) -> Result<Option<aurl_sound::SoundOverride>> {
    Ok(path.map(aurl_sound::SoundOverride::read).transpose()?)
}

/// Parses `--workspace XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX`.
pub fn parse_workspace(text: &str) -> Result<aurl_gym::ur::Workspace> {
    let v = text
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<Vec<_>, _>>()
        .ok()
        .filter(|v| v.len() == 6 && v.iter().all(|x| x.is_finite()))
        .with_context(|| {
            format!("--workspace {text}: six numbers, XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX")
        })?;
    if (0..3).any(|k| v[k] >= v[k + 3]) {
        bail!("--workspace {text}: each minimum below its maximum");
    }
    Ok(aurl_gym::ur::Workspace {
        min: [v[0], v[1], v[2]],
        max: [v[3], v[4], v[5]],
    })
}

/// Parses `--audio`: `twin`, `twin:PORT`, `file:PATH` or a sound card's name.
pub fn parse_audio(text: &str) -> Result<AudioInput> {
    Ok(if text == "twin" {
        AudioInput::Twin {
            port: SOUND_CARD_PORT,
        }
    } else if let Some(port) = text.strip_prefix("twin:") {
        AudioInput::Twin {
            port: port
                .parse()
                .with_context(|| format!("--audio {text}: twin:PORT"))?,
        }
    } else if let Some(path) = text.strip_prefix("file:") {
        AudioInput::File(path.into())
    } else if text.is_empty() {
        bail!("--audio is empty: twin, twin:PORT, file:PATH or a sound card's name")
    } else {
        AudioInput::Device(text.into())
    })
}

/// The pre-flight collision model of `task` from `assets`.
pub fn collision_model(
    assets: &Assets,
    task: &TaskSpec,
    clearance_m: f64,
) -> Result<CellCollision> {
    Ok(CellCollision::for_task(
        task,
        |p| assets.read_text(p),
        clearance_m,
    )?)
}
