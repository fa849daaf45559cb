//! The five dynamic tasks of AuRL, as data (the paper and its authors' code).

use crate::primitive::Movej;
use crate::robot::JointVector;
use crate::space::{Space, SpaceError};
use rand::Rng;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;
use strum::{EnumCount, VariantArray};
use thiserror::Error;

/// The five tasks, in the paper's column order. `EnumCount` sizes [`TaskId::ALL`], so a new
/// variant does not compile until it is listed there; `VariantArray` lets a test check the
/// list's order.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, EnumCount, VariantArray,
)]
#[serde(rename_all = "kebab-case")]
pub enum TaskId {
    Rattling,
    Shaking,
    Swatting,
    StrikingHorizontal,
    StrikingVertical,
}

/// The tool mounted at the flange. `VariantArray` lets the asset test check that every tool has
/// its file and a task that uses it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, VariantArray)]
#[serde(rename_all = "kebab-case")]
pub enum Tool {
    Rattle,
    Tambourine,
    FlySwatter,
    RopeBall,
}

impl Tool {
    /// File stem of the tool's MJCF under `assets/ur10_urdf/tools/`.
    pub fn asset_name(self) -> &'static str {
        match self {
            Tool::Rattle => "rattle",
            Tool::Tambourine => "tambourine",
            Tool::FlySwatter => "fly_swatter",
            Tool::RopeBall => "rope_ball",
        }
    }

    /// Its MJCF description, relative to the asset directory (`assets/ur10_urdf/`).
    pub fn file(self) -> String {
        format!("tools/{}.xml", self.asset_name())
    }
}

/// The robot's URDF, relative to the asset directory (`assets/ur10_urdf/`), which the
/// simulator's scene and the real backend's collision check both read.
pub const ROBOT_FILE: &str = "ur10.urdf";

/// Everything a backend, the collector and the evaluation need to know about one task.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskSpec {
    pub id: TaskId,
    /// The name used on the command line and in datasets.
    pub name: &'static str,
    /// The authors' code name, accepted as an alias.
    pub reference_name: &'static str,
    pub title: &'static str,
    pub tool: Tool,
    /// The action vector, in the reference code's order.
    pub action_space: Space,
    /// Moves to run, in order, to reset the scene before each episode; the last one ends at
    /// `home`.
    pub reset_moves: Vec<Movej>,
    /// The pose every episode starts from.
    pub home: JointVector,
    /// Names of the microphone sites (one audio channel each).
    pub microphones: Vec<&'static str>,
    /// Recording length of the paper, s.
    pub clip_seconds: f64,
    /// Samples at 44.1 kHz that the reference code keeps (100 000 or 90 000).
    pub reference_clip_samples: usize,
    /// Amplitude-envelope frame and hop, in samples at 11 kHz, for the audio-similarity metric.
    pub envelope_frame: usize,
    pub envelope_hop: usize,
    /// How long the reference collector waited after sending the program, s.
    pub wait_after_program: f64,
    /// How long it waited after a reset, s.
    pub wait_after_reset: f64,
}

/// A task name that is none of the five.
#[derive(Debug, Error, Clone, PartialEq)]
#[error(
    "unknown task '{0}'; the tasks are {names} (aliases {aliases})",
    names = listed(TaskId::name),
    aliases = listed(TaskId::reference_name)
)]
pub struct UnknownTask(pub String);

/// Every task's `name`, in [`TaskId::ALL`]'s order, comma-separated.
fn listed(name: fn(TaskId) -> &'static str) -> String {
    TaskId::ALL.map(name).join(", ")
}

/// URScript's default `movej` acceleration and speed, used where the reference does not say.
const MOVEJ_DEFAULT_A: f64 = 1.4;
const MOVEJ_DEFAULT_V: f64 = 1.05;

const RATTLING_HOME: JointVector = [3.0390, -1.4056, 2.0111, -2.1550, -1.5240, 2.2728];
const SHAKING_HOME: JointVector = [3.1389, -1.2803, 2.3625, -4.0936, -1.5236, 2.2717];
const SWATTING_RESET: JointVector = [3.1386, -1.9484, 2.3630, -1.8628, -1.5237, 2.2716];
const HORIZONTAL_RESET: JointVector = [3.0435, -1.0579, 2.1567, -1.7686, -1.5246, 2.2727];
const HORIZONTAL_HOME: JointVector = [3.0435, -1.4079, 2.1566, -1.7686, -1.5246, 2.2727];
const VERTICAL_RESET: JointVector = [3.0445, -1.0582, 2.1565, -5.2998, -1.5246, 2.2728];

fn movej(q: JointVector) -> Movej {
    Movej {
        q,
        a: MOVEJ_DEFAULT_A,
        v: MOVEJ_DEFAULT_V,
    }
}

fn slow_movej(q: JointVector) -> Movej {
    Movej {
        q,
        a: 0.05,
        v: 0.05,
    }
}

impl TaskId {
    pub const ALL: [TaskId; TaskId::COUNT] = [
        TaskId::Rattling,
        TaskId::Shaking,
        TaskId::Swatting,
        TaskId::StrikingHorizontal,
        TaskId::StrikingVertical,
    ];

    pub fn name(self) -> &'static str {
        match self {
            TaskId::Rattling => "rattling",
            TaskId::Shaking => "shaking",
            TaskId::Swatting => "swatting",
            TaskId::StrikingHorizontal => "striking-horizontal",
            TaskId::StrikingVertical => "striking-vertical",
        }
    }

    /// Its work cell's MJCF description, relative to the asset directory.
    pub fn cell_file(self) -> String {
        format!("cells/{}.xml", self.name())
    }

    /// Its sound parameters, relative to the asset directory (with `sound/sensor.toml` and
    /// `sound/materials.toml`).
    pub fn sound_file(self) -> String {
        format!("sound/{}.toml", self.name())
    }

    pub fn reference_name(self) -> &'static str {
        match self {
            TaskId::Rattling => "rattle",
            TaskId::Shaking => "tambourine",
            TaskId::Swatting => "fly_swatter",
            TaskId::StrikingHorizontal => "horizontal_probing",
            TaskId::StrikingVertical => "vertical_probing",
        }
    }

    /// The task's full specification.
    pub fn spec(self) -> TaskSpec {
        let space =
            |dims: &[(&str, f64, f64, bool)]| Space::new(dims).expect("task spaces are valid");
        let common =
            |tool, action_space, reset_moves, home, microphones: Vec<&'static str>| TaskSpec {
                id: self,
                name: self.name(),
                reference_name: self.reference_name(),
                title: "",
                tool,
                action_space,
                reset_moves,
                home,
                microphones,
                clip_seconds: 4.0,
                reference_clip_samples: 90_000,
                envelope_frame: 256,
                envelope_hop: 128,
                wait_after_program: 4.0,
                wait_after_reset: 3.0,
            };
        match self {
            TaskId::Rattling => TaskSpec {
                title: "Rattling a rattle",
                reference_clip_samples: 100_000,
                ..common(
                    Tool::Rattle,
                    space(&[
                        ("elbow_vel", 0.4, 1.1, false),
                        ("acc", 4.0, 9.0, false),
                        ("n", 2.0, 5.0, true),
                    ]),
                    vec![movej(RATTLING_HOME)],
                    RATTLING_HOME,
                    vec!["mic_rattle"],
                )
            },
            TaskId::Shaking => TaskSpec {
                title: "Shaking a tambourine",
                reference_clip_samples: 100_000,
                ..common(
                    Tool::Tambourine,
                    space(&[
                        ("elbow_vel", 0.4, 1.1, false),
                        ("acc", 4.0, 9.0, false),
                        ("n", 3.0, 7.0, true),
                    ]),
                    vec![movej(SHAKING_HOME)],
                    SHAKING_HOME,
                    vec!["mic_tambourine"],
                )
            },
            TaskId::Swatting => TaskSpec {
                title: "Swatting a fly swatter",
                envelope_frame: 64,
                envelope_hop: 32,
                wait_after_program: 2.0,
                wait_after_reset: 1.0,
                ..common(
                    Tool::FlySwatter,
                    space(&[
                        ("base_vel", -0.5, 0.5, false),
                        ("shoulder_vel", 1.2, 1.6, false),
                        ("acc", 2.5, 4.0, false),
                    ]),
                    vec![movej(SWATTING_RESET), movej(SHAKING_HOME)],
                    SHAKING_HOME,
                    vec!["mic_board_left", "mic_board_right"],
                )
            },
            TaskId::StrikingHorizontal => TaskSpec {
                title: "Striking horizontally",
                ..common(
                    Tool::RopeBall,
                    space(&[
                        ("shoulder_vel", -0.7, 0.0, false),
                        ("elbow_vel", 1.3, 1.8, false),
                        ("wrist1_vel", 1.2, 1.8, false),
                        ("acc", 3.5, 4.0, false),
                        ("shoulder_steps", 5.0, 10.0, true),
                        // Drawn from [min(s, w) - 1, max(s, w) - 1]; the box is its hull.
                        ("elbow_steps", 4.0, 9.0, true),
                        ("wrist1_steps", 5.0, 10.0, true),
                    ]),
                    vec![movej(HORIZONTAL_RESET), slow_movej(HORIZONTAL_HOME)],
                    HORIZONTAL_HOME,
                    vec!["mic_box_front", "mic_box_side"],
                )
            },
            TaskId::StrikingVertical => TaskSpec {
                title: "Striking vertically",
                ..common(
                    Tool::RopeBall,
                    space(&[
                        ("base0_vel", -0.7, 0.8, false),
                        ("elbow0_vel", 0.4, 0.9, false),
                        ("wrist1_0_vel", 0.3, 1.0, false),
                        ("shoulder1_vel", -0.7, 0.0, false),
                        ("elbow1_vel", 1.3, 1.8, false),
                        ("wrist1_1_vel", 1.2, 1.8, false),
                        ("acc", 3.5, 4.0, false),
                    ]),
                    vec![
                        movej(VERTICAL_RESET),
                        movej(HORIZONTAL_RESET),
                        slow_movej(HORIZONTAL_HOME),
                    ],
                    HORIZONTAL_HOME,
                    vec!["mic_board_top", "mic_board_side"],
                )
            },
        }
    }
}

impl fmt::Display for TaskId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TaskId {
    type Err = UnknownTask;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let wanted = s.trim().to_ascii_lowercase().replace('_', "-");
        TaskId::ALL
            .into_iter()
            .find(|t| t.name() == wanted || t.reference_name().replace('_', "-") == wanted)
            .ok_or_else(|| UnknownTask(s.to_string()))
    }
}

impl TaskSpec {
    /// Index of the action dimension called `name`.
    pub fn action_index(&self, name: &str) -> Option<usize> {
        self.action_space.names.iter().position(|n| n == name)
    }

    /// A uniform draw of an action, as the reference collector drew them: every dimension from
    /// its range, except striking horizontally's elbow count, drawn from
    /// `[min(s, w) - 1, max(s, w) - 1]` after the shoulder and wrist counts.
    pub fn sample_action<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        let space = &self.action_space;
        let mut action: Vec<f64> = (0..space.dim()).map(|i| space.sample_dim(i, rng)).collect();
        if self.id == TaskId::StrikingHorizontal {
            let (s, w) = (action[4], action[6]);
            action[5] = Space::sample_range(s.min(w) - 1.0, s.max(w) - 1.0, true, rng);
        }
        action
    }

    /// Checks that `action` is one this task can execute.
    pub fn check_action(&self, action: &[f64]) -> Result<(), SpaceError> {
        self.action_space.check(action)
    }

    /// Number of audio channels (one per microphone).
    pub fn channels(&self) -> usize {
        self.microphones.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// `ALL` holds every variant once, in declaration order (the paper's), and each serialises
    /// under its `name`.
    #[test]
    fn all_is_every_task_in_order_under_its_name() {
        assert_eq!(TaskId::ALL.as_slice(), TaskId::VARIANTS);
        for t in TaskId::ALL {
            assert_eq!(
                serde_json::to_string(&t).unwrap(),
                format!("\"{}\"", t.name())
            );
        }
    }

    #[test]
    fn names_and_aliases_parse() {
        for t in TaskId::ALL {
            assert_eq!(t.name().parse::<TaskId>().unwrap(), t);
            assert_eq!(t.reference_name().parse::<TaskId>().unwrap(), t);
            assert_eq!(t.spec().id, t);
        }
        assert_eq!("Fly_Swatter".parse::<TaskId>().unwrap(), TaskId::Swatting);
        assert_eq!(
            "juggling".parse::<TaskId>().unwrap_err().to_string(),
            "unknown task 'juggling'; the tasks are rattling, shaking, swatting, \
             striking-horizontal, striking-vertical (aliases rattle, tambourine, fly_swatter, \
             horizontal_probing, vertical_probing)"
        );
    }

    #[test]
    fn specs_match_the_reference_facts() {
        let r = TaskId::Rattling.spec();
        assert_eq!(r.action_space.low, vec![0.4, 4.0, 2.0]);
        assert_eq!(r.action_space.high, vec![1.1, 9.0, 5.0]);
        assert_eq!(r.action_space.integer, vec![false, false, true]);
        assert_eq!(r.channels(), 1);
        assert_eq!(r.reference_clip_samples, 100_000);
        let sh = TaskId::Shaking.spec();
        assert_eq!(
            (sh.action_space.low[2], sh.action_space.high[2]),
            (3.0, 7.0)
        );
        let sw = TaskId::Swatting.spec();
        assert_eq!((sw.envelope_frame, sw.envelope_hop), (64, 32));
        assert_eq!(sw.home, SHAKING_HOME);
        assert_eq!(sw.reset_moves.len(), 2);
        assert_eq!(sw.channels(), 2);
        assert_eq!(sw.wait_after_program, 2.0);
        let h = TaskId::StrikingHorizontal.spec();
        assert_eq!(h.action_space.dim(), 7);
        assert_eq!(
            h.reset_moves.last().unwrap().a,
            0.05,
            "the move home is slow"
        );
        let v = TaskId::StrikingVertical.spec();
        assert_eq!(v.reset_moves.len(), 3);
        assert_eq!(v.home, h.home);
        for t in TaskId::ALL {
            let s = t.spec();
            assert_eq!(
                s.reset_moves.last().unwrap().q,
                s.home,
                "{t}: the last reset move ends at home"
            );
            assert_eq!(s.clip_seconds, 4.0);
        }
    }

    #[test]
    fn horizontal_elbow_count_is_drawn_between_the_other_counts() {
        let h = TaskId::StrikingHorizontal.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut hit_low = false;
        let mut hit_high = false;
        for _ in 0..3000 {
            let a = h.sample_action(&mut rng);
            h.check_action(&a).unwrap();
            let (s, e, w) = (a[4], a[5], a[6]);
            assert!(e >= s.min(w) - 1.0 && e <= s.max(w) - 1.0, "{a:?}");
            hit_low |= e == s.min(w) - 1.0 && s != w;
            hit_high |= e == s.max(w) - 1.0 && s != w;
        }
        assert!(
            hit_low && hit_high,
            "both ends of the dependent range are drawn"
        );
    }
}
