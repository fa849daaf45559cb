//! Domain randomisation (`aurl collect --randomize FILE`): each draw acts on the model where it
//! says (and MuJoCo's derived constants follow it), the impact meets the drawn mass, a moved
//! microphone is where it was moved to, the defaults come back exactly between episodes (a
//! randomised and then plain collection on one backend equals a plain one byte for byte), the
//! rows record the draws and `verify` holds them to the file, and a mistake is refused by name;
//! rapier, whose world is built from the scene's description, does the same.

mod cli;

use aurl_gym::{Draws, Episode, RobotBackend, TaskId, TaskSpec, Trajectory, Variation, VaryError};
use aurl_learn::collect::{Plan, collect};
use aurl_learn::dataset::{Shard, verify};
use aurl_sim::{SimBackend, SimConfig};
use cli::{arg, assert_fails_naming, aurl, scratch, succeed, tree};
use mujoco_rs::prelude::*;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// Every kind of parameter, on the swatting scene.
const SWATTING: &str = r#"
[randomize]
"mass:swatter_blade" = { scale = [0.8, 1.25] }
"friction:swat_board" = { scale = [0.7, 1.4] }
"contact-timeconst:swatter_blade" = { scale = [0.8, 1.25] }
"contact-dampratio:swatter_blade" = { scale = [0.6, 1.0] }
"joint-stiffness:swatter_bend*" = { scale = [0.7, 1.4] }
"joint-damping:swatter_bend*" = { scale = [0.5, 2.0] }
"mic-y:mic_board_left" = { offset = [-0.01, 0.01] }
"gain" = { scale = [0.8, 1.25] }
"loss:polypropylene" = { scale = [0.5, 2.0] }
"#;

fn variation(text: &str) -> Variation {
    Variation::parse(Path::new("test.toml"), text).unwrap()
}

fn fixed(name: &str, spread: &str, value: f64) -> Variation {
    variation(&format!(
        "[randomize]\n\"{name}\" = {{ {spread} = [{value}, {value}] }}\n"
    ))
}

fn manifest(dir: &Path) -> Vec<aurl_learn::dataset::Record> {
    use aurl_learn::dataset::{Layout, read_manifest, read_metadata};
    let layout = Layout::new(dir);
    read_manifest(&layout, &read_metadata(&layout).unwrap()).unwrap()
}

fn backend() -> SimBackend {
    SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    })
}

fn id(model: &MjModel, kind: MjtObjBase, name: &str) -> usize {
    model.name_to_id(kind, name).unwrap()
}

/// Where the rows below read.
struct Ids {
    blade: usize,
    swatter: usize,
    board_geom: usize,
    blade_geom: usize,
    joint: usize,
    dof: usize,
}

/// One row a parameter: what the draw's array holds afterwards, against the default's.
#[test]
fn each_draw_acts_where_it_says_and_the_defaults_come_back() {
    let spec = TaskId::Swatting.spec();
    let mut sim = backend();
    sim.reset(&spec, 1).unwrap();
    let default = sim.model().unwrap().clone();
    let body = |m: &MjModel, n| id(m, MjtObjBase::mjOBJ_BODY, n);
    let geom_of = |m: &MjModel, n| {
        let b = body(m, n);
        (0..m.ngeom() as usize)
            .find(|&g| m.geom_bodyid()[g] as usize == b)
            .unwrap()
    };
    let joint = |m: &MjModel| id(m, MjtObjBase::mjOBJ_JOINT, "swatter_bend2");
    let dof = |m: &MjModel| m.jnt_dofadr()[joint(m)] as usize;
    let site = |m: &MjModel| id(m, MjtObjBase::mjOBJ_SITE, "mic_board_left");
    type Read = fn(&MjModel, &Ids) -> f64;
    let rows: [(&str, &str, f64, Read, f64); 8] = [
        // name, spread, draw, the value read, what it must become relative to the default's
        (
            "mass:swatter_blade",
            "scale",
            1.2,
            |m, i| m.body_mass()[i.blade],
            1.2,
        ),
        (
            "mass:swatter_blade",
            "scale",
            1.2,
            |m, i| m.body_inertia()[i.blade][1],
            1.2,
        ),
        (
            "friction:swat_board",
            "scale",
            0.75,
            |m, i| m.geom_friction()[i.board_geom][0],
            0.75,
        ),
        (
            "contact-timeconst:swatter_blade",
            "scale",
            1.1,
            |m, i| m.geom_solref()[i.blade_geom][0],
            1.1,
        ),
        (
            "contact-dampratio:swatter_blade",
            "scale",
            0.7,
            |m, i| m.geom_solref()[i.blade_geom][1],
            0.7,
        ),
        (
            "joint-stiffness:swatter_bend*",
            "scale",
            1.3,
            |m, i| m.jnt_stiffness()[i.joint],
            1.3,
        ),
        (
            "joint-damping:swatter_bend*",
            "scale",
            2.0,
            |m, i| m.dof_damping()[i.dof],
            2.0,
        ),
        // MuJoCo's derived constants follow the edit: the swatter's subtree weighs more (NaN:
        // checked against the blade's added mass below).
        (
            "mass:swatter_blade",
            "scale",
            1.2,
            |m, i| m.body_subtreemass()[i.swatter],
            f64::NAN,
        ),
    ];
    let read_at = |m: &MjModel, read: Read| {
        let ids = Ids {
            blade: body(m, "swatter_blade"),
            swatter: body(m, "swatter"),
            board_geom: geom_of(m, "swat_board"),
            blade_geom: geom_of(m, "swatter_blade"),
            joint: joint(m),
            dof: dof(m),
        };
        read(m, &ids)
    };
    for (name, spread, value, read, ratio) in rows {
        let v = fixed(name, spread, value);
        sim.vary(&spec, &v, &v.draw(0)).unwrap();
        sim.reset(&spec, 1).unwrap();
        let (before, after) = (read_at(&default, read), read_at(sim.model().unwrap(), read));
        if ratio.is_nan() {
            let blade = default.body_mass()[body(&default, "swatter_blade")];
            assert!(
                (after - before - 0.2 * blade).abs() < 1e-12,
                "{name}: subtree mass {before} -> {after}, the blade weighs {blade}"
            );
        } else {
            assert!(
                (after / before - ratio).abs() < 1e-12,
                "{name}: {before} -> {after}, not times {ratio}"
            );
        }
        // The next reset without a draw is at the defaults.
        sim.reset(&spec, 1).unwrap();
        assert_eq!(
            read_at(sim.model().unwrap(), read).to_bits(),
            before.to_bits(),
            "{name}: the default is back"
        );
    }
    let v = fixed("mic-y:mic_board_left", "offset", 0.01);
    sim.vary(&spec, &v, &v.draw(0)).unwrap();
    // In force from the next reset, not before it.
    assert_eq!(
        sim.model().unwrap().site_pos()[site(sim.model().unwrap())][1],
        default.site_pos()[site(&default)][1]
    );
    sim.reset(&spec, 1).unwrap();
    let (s0, s1) = (site(&default), site(sim.model().unwrap()));
    assert_eq!(
        sim.model().unwrap().site_pos()[s1][1],
        default.site_pos()[s0][1] + 0.01
    );
}

/// A moved microphone is where it was moved to when the episode runs.
#[test]
fn a_moved_microphone_is_at_its_new_place() {
    let spec = TaskId::StrikingVertical.spec();
    let where_is = |sim: &SimBackend| {
        let m = sim.model().unwrap();
        sim.data().unwrap().site_xpos()[id(m, MjtObjBase::mjOBJ_SITE, "mic_board_side")]
    };
    let mut plain = backend();
    plain.reset(&spec, 4).unwrap();
    let mut moved = backend();
    let v = fixed("mic-z:mic_board_side", "offset", -0.02);
    moved.vary(&spec, &v, &v.draw(0)).unwrap();
    moved.reset(&spec, 4).unwrap();
    let (a, b) = (where_is(&plain), where_is(&moved));
    let shift = ((0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>()).sqrt();
    assert!((shift - 0.02).abs() < 1e-9, "moved {shift} m, not 0.02");
}

/// The effective mass (kg) that the first strike of the ball on the vertical board meets, on
/// `engine`, at the defaults and with the ball twice as heavy (`aurl sim --task
/// striking-vertical --random --seed 0`: one strike).
fn first_strike_masses<B: RobotBackend>(engine: impl Fn() -> B) -> (f64, f64)
where
    B::Error: std::fmt::Debug,
{
    let spec = TaskId::StrikingVertical.spec();
    let action =
        spec.sample_action(&mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0));
    let t = aurl_gym::trajectory(&spec, &action).unwrap();
    let strikes = aurl_sound::StrikeBodies::of(&aurl_gym::Assets::Embedded, spec.id).unwrap();
    let first_strike_mass = |variation: Option<&Variation>| {
        let mut sim = engine();
        if let Some(v) = variation {
            sim.vary(&spec, v, &v.draw(0)).unwrap();
        }
        sim.reset(&spec, 2).unwrap();
        let contacts = sim.execute(&t).unwrap().contacts.unwrap();
        contacts
            .strikes(|name| strikes.contains(name))
            .next()
            .expect("the ball strikes the board")
            .effective_mass
    };
    let plain = first_strike_mass(None);
    let heavy = first_strike_mass(Some(&fixed("mass:ball", "scale", 2.0)));
    eprintln!("first strike's effective mass: {plain:.5} kg, {heavy:.5} kg with the ball x2");
    assert!(
        (1.8..=2.0).contains(&(heavy / plain)),
        "effective mass {plain} kg -> {heavy} kg for a ball twice as heavy"
    );
    (plain, heavy)
}

/// The first strike of the ball on the board meets a heavier ball: the effective mass the
/// impact records (the ball, with the rope behind it) rises by most of the ball's factor.
#[test]
fn the_impact_meets_the_drawn_mass() {
    first_strike_masses(backend);
}

/// `backend` shared between collections, so that one backend runs a randomised collection and
/// then a plain one, as a long-lived worker would.
struct Shared(Arc<Mutex<SimBackend>>);

impl RobotBackend for Shared {
    type Error = aurl_sim::SimError;
    fn name(&self) -> &str {
        "mujoco"
    }
    fn sample_rate(&self) -> u32 {
        aurl_gym::SAMPLE_RATE
    }
    fn reset(&mut self, task: &TaskSpec, seed: u64) -> Result<(), Self::Error> {
        self.0.lock().unwrap().reset(task, seed)
    }
    fn execute(&mut self, trajectory: &Trajectory) -> Result<Episode, Self::Error> {
        self.0.lock().unwrap().execute(trajectory)
    }
    fn describe(&self, task: &TaskSpec) -> Result<serde_json::Value, Self::Error> {
        self.0.lock().unwrap().describe(task)
    }
    fn summarize(&self, episode: &Episode) -> Option<aurl_gym::ContactSummary> {
        self.0.lock().unwrap().summarize(episode)
    }
    fn vary(&mut self, task: &TaskSpec, v: &Variation, draws: &Draws) -> Result<(), VaryError> {
        self.0.lock().unwrap().vary(task, v, draws)
    }
}

#[test]
fn a_randomised_collection_records_its_draws_and_leaves_the_defaults_as_they_were() {
    let dir = scratch("randomize", "collections");
    let v = variation(SWATTING);
    let plan = |variation: Option<Variation>| Plan {
        spec: TaskId::Swatting.spec(),
        actions: 3,
        repeats: 2,
        seed: 11,
        shard: Shard::WHOLE,
        jobs: 1,
        command: "test".into(),
        variation,
        frames: None,
    };
    let shared = Arc::new(Mutex::new(backend()));
    let share = || Ok::<_, aurl_sim::SimError>(Shared(shared.clone()));
    let [varied, after, plain] = ["varied", "plain-after-varied", "plain"].map(|n| dir.join(n));
    collect(&varied, &plan(Some(v.clone())), share, &|_, _| {}).unwrap();
    collect(&after, &plan(None), share, &|_, _| {}).unwrap();
    collect(
        &plain,
        &plan(None),
        || Ok::<_, aurl_sim::SimError>(backend()),
        &|_, _| {},
    )
    .unwrap();
    let (a, p) = (tree(&after), tree(&plain));
    let differ: Vec<&String> = p.keys().filter(|k| a.get(*k) != p.get(*k)).collect();
    assert!(
        differ.is_empty() && a.len() == p.len(),
        "a plain collection after a randomised one differs in {differ:?}"
    );

    // The rows hold each episode's draws, which its seed gives; the sound is another.
    let report = verify(&varied).unwrap();
    assert!(report.is_ok(), "{:?}", report.problems);
    let rows = manifest(&varied);
    assert_eq!(rows.len(), 6);
    let mut distinct = std::collections::BTreeSet::new();
    for row in &rows {
        let draws = row
            .variation
            .as_ref()
            .expect("a varied row holds its draws");
        assert_eq!(draws, &v.draw(row.seed.unwrap()));
        assert_eq!(draws.len(), v.randomize.len());
        distinct.insert(format!("{draws:?}"));
    }
    assert_eq!(distinct.len(), 6, "every episode draws its own parameters");
    let (vt, pt) = (tree(&varied), tree(&plain));
    assert_ne!(vt["episodes/000000.wav"], pt["episodes/000000.wav"]);

    // A row whose draws are not its seed's is named.
    let row = varied.join("episodes/000003.json");
    let text = std::fs::read_to_string(&row).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["variation"]["gain"] = serde_json::json!(1.0);
    std::fs::write(&row, serde_json::to_string(&json).unwrap()).unwrap();
    let report = verify(&varied).unwrap();
    assert!(
        report
            .problems
            .iter()
            .any(|p| p.contains("000003") && p.contains("variation")),
        "{:?}",
        report.problems
    );
}

/// `aurl collect` of 2 swatting actions, once each, at seed 3, into `out`, drawing what
/// `variation` names, with `extra` words.
fn collect_swatting(out: &Path, variation: &Path, extra: &[&str]) -> std::process::Output {
    let mut words = vec![
        "collect",
        "--task",
        "swatting",
        "--actions",
        "2",
        "--repeats",
        "1",
        "--seed",
        "3",
        "--out",
        arg(out),
        "--randomize",
        arg(variation),
    ];
    words.extend(extra);
    aurl(words)
}

#[test]
fn the_command_line_draws_replays_and_refuses_by_name() {
    let dir = scratch("randomize", "cli");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("vary.toml");
    std::fs::write(&file, SWATTING).unwrap();
    let other = dir.join("other.toml");
    std::fs::write(&other, "[randomize]\ngain = { scale = [0.5, 2.0] }\n").unwrap();
    let data = dir.join("data");
    assert!(collect_swatting(&data, &file, &[]).status.success());
    succeed(&["dataset", "verify", arg(&data)]);
    assert_fails_naming(
        &collect_swatting(&data, &other, &[]),
        "another file",
        &["variation"],
    );

    // A row is replayed from its seed and the file: the same WAV.
    let rows = manifest(&data);
    let row = &rows[1];
    let action: Vec<String> = row.action.iter().map(|a| a.to_string()).collect();
    let seed = row.seed.unwrap().to_string();
    let wav = dir.join("replay.wav");
    let listened = succeed(&[
        "listen",
        "--task",
        "swatting",
        "--action",
        &action.join(","),
        "--seed",
        &seed,
        "--randomize",
        arg(&file),
        "-o",
        arg(&wav),
    ]);
    assert!(
        listened.contains("drawn: contact-dampratio:swatter_blade"),
        "{listened}"
    );
    assert_eq!(
        std::fs::read(&wav).unwrap(),
        std::fs::read(data.join(&row.audio)).unwrap(),
        "the replay is the episode"
    );

    // Shards of one randomised collection merge into it: the same rows, draws and WAVs.
    let shards: Vec<std::path::PathBuf> = ["0/2", "1/2"]
        .iter()
        .map(|k| {
            let out = dir.join(format!("shard{}", &k[..1]));
            let o = collect_swatting(&out, &file, &["--shard", k]);
            assert!(o.status.success(), "{}", cli::text(&o));
            out
        })
        .collect();
    let merged = dir.join("merged");
    succeed(&[
        "dataset",
        "merge",
        arg(&shards[0]),
        arg(&shards[1]),
        "--out",
        arg(&merged),
    ]);
    succeed(&["dataset", "verify", arg(&merged)]);
    let (whole, joined) = (tree(&data), tree(&merged));
    for (name, bytes) in &whole {
        if name.starts_with("episodes/") || name == "manifest.jsonl" {
            assert!(joined[name] == *bytes, "{name} differs once merged");
        }
    }

    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[randomize]\n\"mass:blade\" = { scale = [0.5, 2.0] }\n",
    )
    .unwrap();
    let fresh = dir.join("fresh");
    let o = collect_swatting(&fresh, &bad, &[]);
    assert_fails_naming(
        &o,
        "a body the scene lacks",
        &["mass:blade", "swatter_blade"],
    );
    assert!(
        !fresh.join("episodes").exists()
            || std::fs::read_dir(fresh.join("episodes"))
                .unwrap()
                .next()
                .is_none(),
        "nothing written"
    );
    // rapier draws the same parameters from the same seeds.
    let rapier = dir.join("rapier");
    let o = collect_swatting(&rapier, &file, &["--backend", "rapier"]);
    assert!(o.status.success(), "{}", cli::text(&o));
    succeed(&["dataset", "verify", arg(&rapier)]);
    assert_eq!(manifest(&rapier)[0].variation, manifest(&data)[0].variation);
    assert_eq!(manifest(&rapier)[1].variation, manifest(&data)[1].variation);
}

/// The files under assets/randomize/ name only what their task's scene has, and an episode
/// runs with their draws.
#[test]
fn the_shipped_files_apply_to_their_tasks() {
    for task in TaskId::ALL {
        let spec = task.spec();
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets/randomize")
            .join(format!("{}.toml", spec.name));
        let v = Variation::read(&path).unwrap();
        let mut sim = backend();
        sim.vary(&spec, &v, &v.draw(1))
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let action = spec
            .sample_action(&mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1));
        sim.reset(&spec, 1).unwrap();
        let episode = sim.execute(&aurl_gym::trajectory(&spec, &action).unwrap());
        assert!(episode.unwrap().audio.is_some(), "{}", spec.name);
    }
}

/// One microphone drawn 6.02 dB more sensitive: its channel doubles, the other's samples stay
/// as they were. The converter's noise floor comes after the gain and is the same sequence in
/// both episodes, so twice the plain channel differs from the louder one by that noise alone.
#[test]
fn a_microphone_s_gain_moves_its_channel_only() {
    let spec = TaskId::Swatting.spec();
    let t = aurl_gym::trajectory(&spec, &spec.action_space.high).unwrap();
    let mut noise_sigma = 0.0;
    let mut record = |v: Option<&Variation>| {
        let mut sim = backend();
        if let Some(v) = v {
            sim.vary(&spec, v, &v.draw(0)).unwrap();
        }
        sim.reset(&spec, 3).unwrap();
        let audio = sim.execute(&t).unwrap().audio.unwrap();
        noise_sigma = 10f64.powf(sim.sound().unwrap().params().sensor.noise_floor_dbfs / 20.0);
        audio
    };
    let plain = record(None);
    let louder = record(Some(&fixed(
        "mic-gain:mic_board_left",
        "offset",
        20.0 * 2f64.log10(),
    )));
    assert_eq!(plain.channels[1], louder.channels[1]);
    let rms = |c: &mut dyn Iterator<Item = f64>| {
        let (sum, n) = c.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
        (sum / n as f64).sqrt()
    };
    let (left, loud) = (&plain.channels[0], &louder.channels[0]);
    let signal = rms(&mut left.iter().map(|x| f64::from(*x)));
    let residual = rms(&mut left
        .iter()
        .zip(loud)
        .map(|(p, l)| f64::from(*l) - 2.0 * f64::from(*p)));
    assert!(
        signal > 4.0 * noise_sigma,
        "the plain channel ({signal:.2e} rms) stands above the noise floor ({noise_sigma:.2e})"
    );
    assert!(
        residual < 1.2 * noise_sigma,
        "the louder channel is twice the plain one but for {residual:.2e} rms, more than the noise floor's {noise_sigma:.2e}"
    );
}

/// On rapier: a varied episode sounds otherwise, the next plain one is a fresh backend's to the
/// sample, and a heavier ball's strike meets its mass there too.
#[test]
fn rapier_varies_for_one_episode_and_comes_back() {
    use aurl_sim_rapier::{RapierBackend, RapierConfig};
    let rapier = || {
        RapierBackend::new(RapierConfig {
            keep_contact_samples: false,
            ..RapierConfig::default()
        })
    };
    let spec = TaskId::Swatting.spec();
    let t = aurl_gym::trajectory(&spec, &spec.action_space.high).unwrap();
    let v = variation(SWATTING);
    let mut shared = rapier();
    shared.vary(&spec, &v, &v.draw(4)).unwrap();
    shared.reset(&spec, 4).unwrap();
    let varied = shared.execute(&t).unwrap().audio.unwrap();
    shared.reset(&spec, 4).unwrap();
    let after = shared.execute(&t).unwrap().audio.unwrap();
    let mut fresh = rapier();
    fresh.reset(&spec, 4).unwrap();
    let plain = fresh.execute(&t).unwrap().audio.unwrap();
    assert!(after.channels == plain.channels, "the defaults came back");
    assert!(
        varied.channels != plain.channels,
        "the draws changed the sound"
    );

    first_strike_masses(rapier);
}
