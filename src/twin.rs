//! The emulated controller's plant: the MuJoCo simulator, so that `aurl twin` moves the arm as
//! the controller model and the physics say and its sound card plays the simulated sound. It
//! lives in the command, not in `aurl-real`, which must not depend on the simulator.

use aurl_gym::robot::{JointVector, UR10_CB3};
use aurl_gym::ur::{Motion, Program, follow};
use aurl_gym::{RobotBackend, SAMPLE_RATE, SpeedjRow, TaskSpec, Trajectory};
use aurl_real::emulator::{Plant, PlantRun};
use aurl_sim::{SimBackend, SimConfig};

/// The capture-to-command latency the twin's simulator is given, s: the real backend's
/// pre-roll, so that what it records through the twin starts where the simulator's recording
/// does.
pub fn twin_sim_config(mut config: SimConfig, pre_roll_s: f64) -> SimConfig {
    config.start_latency = (pre_roll_s, pre_roll_s);
    config.keep_contact_samples = false;
    config
}

pub struct SimPlant {
    backend: SimBackend,
    task: TaskSpec,
    /// The seed of the next reset: the twin's first is `seed`, each one after it the next.
    next_seed: u64,
    /// Reset and not yet run: where an episode may start.
    ready: bool,
}

impl SimPlant {
    pub fn new(config: SimConfig, task: TaskSpec, seed: u64) -> SimPlant {
        SimPlant {
            backend: SimBackend::new(config),
            task,
            next_seed: seed,
            ready: false,
        }
    }
}

fn close(a: &JointVector, b: &JointVector, tolerance: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tolerance)
}

impl Plant for SimPlant {
    fn sample_rate(&self) -> u32 {
        SAMPLE_RATE
    }

    fn channel_names(&self) -> Vec<String> {
        self.task
            .microphones
            .iter()
            .map(|m| m.to_string())
            .collect()
    }

    fn run(&mut self, program: &Program, from: &JointVector) -> Result<PlantRun, String> {
        let home = self.task.home;
        let moves = program
            .motions
            .iter()
            .all(|m| matches!(m, Motion::Movej(_)));
        if moves {
            // A reset: the controller model moves the arm; the scene is then the simulator's
            // own reset at home, with the loose parts settled.
            let run = PlantRun::from(
                follow(&UR10_CB3, program.motions.iter().copied(), from)
                    .map_err(|e| e.to_string())?,
            );
            let end = run.joints.last().map_or(*from, |s| s.q);
            if run.fault.is_none() {
                if !close(&end, &home, 1e-6) {
                    return Err(format!(
                        "the twin simulates {}, whose reset ends at home {home:?}; this program ends at {end:?}",
                        self.task.name
                    ));
                }
                let seed = self.next_seed;
                self.next_seed += 1;
                self.backend
                    .reset(&self.task, seed)
                    .map_err(|e| format!("the simulator's reset: {e}"))?;
                self.ready = true;
            }
            let frames = (run.program_end * f64::from(SAMPLE_RATE)) as usize + 1;
            return Ok(PlantRun {
                audio: vec![vec![0.0; frames]; self.task.microphones.len()],
                ..run
            });
        }
        let (rows, stop) = match program.motions.split_last() {
            Some((Motion::Stopj { acc }, rows)) => {
                let rows = rows
                    .iter()
                    .map(|m| match m {
                        Motion::Speedj { qd, acc } => Ok(SpeedjRow { qd: *qd, acc: *acc }),
                        other => Err(format!("{other:?} among an episode's speedj rows")),
                    })
                    .collect::<Result<Vec<_>, String>>()?;
                (rows, *acc)
            }
            _ => {
                return Err(
                    "the twin runs resets (movej moves) and episodes (speedj rows, then a stopj), as aurl sends them"
                        .into(),
                );
            }
        };
        if !self.ready || !close(from, &home, 1e-3) {
            return Err(format!(
                "an episode must start from a reset: the simulator's scene starts at {}'s home",
                self.task.name
            ));
        }
        self.ready = false;
        let trajectory = Trajectory {
            task: self.task.id,
            action: Vec::new(),
            rows,
            stop_acc: stop,
            wait_after: self.task.wait_after_program,
        };
        let episode = self
            .backend
            .execute(&trajectory)
            .map_err(|e| format!("the simulator: {e}"))?;
        let audio = episode.audio.map(|a| a.channels).unwrap_or_default();
        Ok(PlantRun {
            joints: episode.joints.samples,
            audio,
            program_start: episode.timing.program_start,
            program_end: episode.timing.program_end,
            fault: episode.timing.fault,
        })
    }
}
