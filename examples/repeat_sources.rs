//! What makes two repeats of one action sound apart, per task. The paper's normalised distance
//! of random pairs (Table 2's Random row: how many spreads of repeats a wrong action's sound
//! lies from the right one's) depends as much on how repeats differ as on how actions do, so
//! this measures it with the repeats' sources of difference taken apart:
//!
//! - `every source`: each repeat its own seed (the loose parts' initial state, the rope's tilt,
//!   the controller's tick phase, the sensor's noise) and its own start latency, as collected;
//! - `no latency jitter`: each repeat its own seed, the start latency fixed at its mean;
//! - `latency alone`: one seed for every repeat, the latency stepped across its range.
//!
//! Each prints the repeats' mean envelope distance and its spread, and the random pairs on
//! that scale (the first repeat of one action against the second of another).
//!
//!     cargo run --example repeat_sources -- [ACTIONS] [REPEATS] [TASK...]
//!
//! With `AURL_ASSETS=DIR` it reads a copy of `assets/ur10_urdf/` instead of the embedded one,
//! for measuring a change of a tool (more beads, say) before making it.

use aurl_gym::Assets;
use aurl_gym::ur::START_LATENCY_S;
use aurl_gym::{Audio, RobotBackend, TaskId, TaskSpec, trajectory};
use aurl_learn::similarity::{RepeatStats, audio_distance};
use aurl_sim::{SimBackend, SimConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// One simulator per start latency (`None`: the shipped range), each loading a task's scene
/// once rather than once an episode.
#[derive(Default)]
struct Backends(HashMap<Option<u64>, SimBackend>);

impl Backends {
    fn record(
        &mut self,
        spec: &TaskSpec,
        action: &[f64],
        seed: u64,
        latency: Option<f64>,
    ) -> Audio {
        let backend = self.0.entry(latency.map(f64::to_bits)).or_insert_with(|| {
            let mut config = SimConfig {
                keep_contact_samples: false,
                assets: std::env::var_os("AURL_ASSETS")
                    .map_or(Assets::Embedded, |d| Assets::Dir(d.into())),
                ..SimConfig::default()
            };
            if let Some(l) = latency {
                config.start_latency = (l, l);
            }
            SimBackend::new(config)
        });
        backend.reset(spec, seed).expect("reset");
        backend
            .execute(&trajectory(spec, action).expect("a valid action"))
            .expect("execute")
            .audio
            .expect("sound")
    }
}

/// The repeats' scale and the mean of the random pairs on it.
fn statistics(clips: &[Vec<Audio>], spec: &TaskSpec) -> (RepeatStats, f64) {
    let groups: Vec<Vec<&Audio>> = clips.iter().map(|r| r.iter().collect()).collect();
    let repeats = RepeatStats::of(&groups, spec).expect("repeats that differ");
    let mut random = Vec::new();
    for i in 0..clips.len() {
        for j in i + 1..clips.len() {
            let d = audio_distance(&clips[i][0], &clips[j][1], spec).expect("distance");
            random.push(repeats.normalise(d));
        }
    }
    (repeats, random.iter().sum::<f64>() / random.len() as f64)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let number = |i: usize, default: usize| {
        args.get(i)
            .and_then(|a| a.parse::<usize>().ok())
            .unwrap_or(default)
    };
    let (actions, repeats) = (number(0, 10), number(1, 5).max(2));
    let tasks: Vec<TaskId> = args
        .iter()
        .filter_map(|a| a.parse::<TaskId>().ok())
        .collect();
    let tasks = if tasks.is_empty() {
        TaskId::ALL.to_vec()
    } else {
        tasks
    };
    let (lo, hi) = START_LATENCY_S;
    let mut backends = Backends::default();
    for task in tasks {
        let spec = task.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(3000 + task as u64);
        let drawn: Vec<Vec<f64>> = (0..actions).map(|_| spec.sample_action(&mut rng)).collect();
        let seed = |r: usize| 20_000 + r as u64;
        let latency = |r: usize| lo + (hi - lo) * r as f64 / (repeats - 1) as f64;
        type Recipe<'a> = (&'a str, Box<dyn Fn(usize) -> (u64, Option<f64>) + 'a>);
        let recipes: [Recipe; 3] = [
            ("every source", Box::new(|r| (seed(r), None))),
            (
                "no latency jitter",
                Box::new(|r| (seed(r), Some((lo + hi) / 2.0))),
            ),
            ("latency alone", Box::new(|r| (seed(0), Some(latency(r))))),
        ];
        println!("{} ({actions} actions x {repeats} repeats):", spec.name);
        for (name, recipe) in &recipes {
            let clips: Vec<Vec<Audio>> = drawn
                .iter()
                .map(|action| {
                    (0..repeats)
                        .map(|r| {
                            let (s, l) = recipe(r);
                            backends.record(&spec, action, s, l)
                        })
                        .collect()
                })
                .collect();
            let (scale, random) = statistics(&clips, &spec);
            println!(
                "  {name:>18}: repeats {:.4} +- {:.4}, random pairs on that scale {random:.2}",
                scale.mean, scale.std
            );
        }
    }
}
