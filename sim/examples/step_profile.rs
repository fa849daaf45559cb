//! Where a simulated episode's time goes, and how Python MuJoCo compares on the same work.
//!
//! For each task it runs one episode at the middle of its action space and prints
//! MuJoCo's own timers per physics step. Then it exports the compiled scene (MJB), the settled
//! state and the servo reference of every physics step, and replays that episode twice: in Rust
//! (MuJoCo steps plus this crate's contact recorder) and, where `python3 -c "import mujoco"`
//! works, in Python MuJoCo doing the same per-contact work (`mj_contactForce`, two
//! `mj_objectVelocity`) in the plain loop a Python user would write. Both replays step the full
//! 4 s recording.
//!
//! Run: `cargo run --release -p aurl-sim --example step_profile [-- PYTHON]`.

use aurl_gym::{JointLog, RobotBackend, TaskId, trajectory};
use aurl_sim::contacts::ContactRecorder;
use aurl_sim::{SimBackend, SimConfig};
use mujoco_rs::mujoco_c::{mjcb_time, mjtTimer};
use mujoco_rs::prelude::*;
use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;
use std::time::Instant;

static START: OnceLock<Instant> = OnceLock::new();

extern "C" fn now() -> f64 {
    START.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// The servo reference (position, speed per joint, interleaved as the actuators are) at every
/// physics step, rebuilt from the controller's targets logged at each tick.
fn servo_trace(log: &JointLog, steps: usize, dt: f64) -> Vec<f64> {
    let period = 1.0 / log.rate_hz;
    let first = log.samples[0];
    let mut trace = Vec::with_capacity(steps * 12);
    let mut tick = 0;
    for k in 0..steps {
        let t = k as f64 * dt;
        while tick + 1 < log.samples.len() && log.samples[tick + 1].t <= t + 1e-9 {
            tick += 1;
        }
        let s = log.samples[tick];
        let (q, qd) = if t + 1e-9 < first.t {
            (first.q_target, [0.0; 6])
        } else {
            let next_qd = log
                .samples
                .get(tick + 1)
                .map_or(s.qd_target, |n| n.qd_target);
            let tau = t - s.t;
            let mut q = [0.0; 6];
            let mut qd = [0.0; 6];
            for j in 0..6 {
                let qdd = (next_qd[j] - s.qd_target[j]) / period;
                q[j] = s.q_target[j] + s.qd_target[j] * tau + 0.5 * qdd * tau * tau;
                qd[j] = s.qd_target[j] + qdd * tau;
            }
            (q, qd)
        };
        for j in 0..6 {
            trace.push(q[j]);
            trace.push(qd[j]);
        }
    }
    trace
}

fn write_f64(path: &Path, values: &[f64]) {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).expect("write");
}

const PYTHON_REPLAY: &str = r#"
import sys, time, numpy as np, mujoco
d_ = sys.argv[1]
m = mujoco.MjModel.from_binary_path(d_ + "/scene.mjb")
d = mujoco.MjData(m)
qpos = np.fromfile(d_ + "/qpos.f64", dtype="<f8"); qvel = np.fromfile(d_ + "/qvel.f64", dtype="<f8")
ctrl = np.fromfile(d_ + "/ctrl.f64", dtype="<f8").reshape(-1, m.nu)
f6 = np.zeros(6); v1 = np.zeros(6); v2 = np.zeros(6)
best = float("inf")
for _ in range(5):
    d.qpos[:] = qpos; d.qvel[:] = qvel; d.time = 0.0; mujoco.mj_forward(m, d)
    n = 0
    t0 = time.perf_counter()
    for k in range(ctrl.shape[0]):
        d.ctrl[:] = ctrl[k]
        mujoco.mj_step(m, d)
        for i in range(d.ncon):
            c = d.contact[i]
            if c.exclude != 0:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, c.geom1, v1, 0)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, c.geom2, v2, 0)
            n += 1
    best = min(best, time.perf_counter() - t0)
print(best * 1e3, n)
"#;

fn main() {
    let python = std::env::args().nth(1).unwrap_or_else(|| "python3".into());
    let have_python = Command::new(&python)
        .args(["-c", "import mujoco, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    let out = std::env::temp_dir().join("aurl-step-profile");
    std::fs::create_dir_all(&out).expect("temp dir");
    let mut backend = SimBackend::new(SimConfig {
        stop_when_still: false,
        ..SimConfig::default()
    });
    println!(
        "{:<20} {:>8} {:>7} {:>9} {:>9} {:>8} | {:>10} {:>11} {:>9} {:>6}",
        "task",
        "step us",
        "coll.",
        "solver",
        "smooth",
        "contacts",
        "Rust replay",
        "Python replay",
        "contacts",
        "ratio"
    );
    for task in TaskId::ALL {
        let spec = task.spec();
        let t = trajectory(&spec, &spec.action_space.center()).expect("valid action");
        // MuJoCo's timers cost time themselves: on for the profiled episode only, off for the
        // replays, as in Python. SAFETY: this program runs MuJoCo on this thread only.
        unsafe { mjcb_time = None };
        backend.reset(&spec, 1).expect("reset");
        let (qpos, qvel) = {
            let data = backend.data().expect("reset");
            (data.qpos().to_vec(), data.qvel().to_vec())
        };
        // Timers count from here: the episode only.
        let model = backend.model().expect("reset").clone();
        unsafe { mjcb_time = Some(now) };
        let episode = backend.execute(&t).expect("episode");
        let data = backend.data().expect("reset");
        let timers = data.timer();
        let steps = timers[mjtTimer::mjTIMER_STEP as usize].number.max(1) as f64;
        let us = |k: mjtTimer| timers[k as usize].duration / steps * 1e6;
        let step_us = us(mjtTimer::mjTIMER_STEP);
        let collision = us(mjtTimer::mjTIMER_POS_COLLISION);
        let solver = us(mjtTimer::mjTIMER_CONSTRAINT);
        let smooth = step_us - collision - solver;
        let contacts = episode.contacts.as_ref().map_or(0, |c| c.samples.len());
        unsafe { mjcb_time = None };

        let dt = model.opt().timestep;
        let n_steps = (spec.clip_seconds / dt).round() as usize;
        let trace = servo_trace(&episode.joints, n_steps, dt);
        let dir = out.join(spec.name);
        std::fs::create_dir_all(&dir).expect("dir");
        model.save_to_file(dir.join("scene.mjb")).expect("save mjb");
        write_f64(&dir.join("qpos.f64"), &qpos);
        write_f64(&dir.join("qvel.f64"), &qvel);
        write_f64(&dir.join("ctrl.f64"), &trace);

        let mut rust_ms = f64::INFINITY;
        let mut rust_contacts = 0;
        let mut replay = MjData::new(&model);
        let mut recorder = ContactRecorder::new(&model);
        for _ in 0..5 {
            replay.qpos_mut().copy_from_slice(&qpos);
            replay.qvel_mut().copy_from_slice(&qvel);
            replay.set_time(0.0);
            replay.forward();
            let start = Instant::now();
            for k in 0..n_steps {
                replay
                    .ctrl_mut()
                    .copy_from_slice(&trace[k * 12..(k + 1) * 12]);
                let time = replay.time();
                replay.step();
                recorder.record(&replay, time);
            }
            rust_contacts = recorder.finish().samples.len();
            rust_ms = rust_ms.min(start.elapsed().as_secs_f64() * 1e3);
        }
        let python = have_python.then(|| {
            let o = Command::new(&python)
                .arg("-c")
                .arg(PYTHON_REPLAY)
                .arg(&dir)
                .output()
                .expect("python");
            let text = String::from_utf8_lossy(&o.stdout).to_string();
            let mut it = text.split_whitespace();
            let ms: f64 = it.next().and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
            let n: usize = it.next().and_then(|v| v.parse().ok()).unwrap_or(0);
            (ms, n)
        });
        let (py_ms, py_n) = python.unwrap_or((f64::NAN, 0));
        println!(
            "{:<20} {:>8.1} {:>7.1} {:>9.1} {:>9.1} {:>8} | {:>8.1} ms {:>8.1} ms {:>9} {:>5.1}x",
            spec.name,
            step_us,
            collision,
            solver,
            smooth,
            contacts,
            rust_ms,
            py_ms,
            format!("{rust_contacts}/{py_n}"),
            py_ms / rust_ms
        );
    }
    if !have_python {
        println!(
            "({python} with mujoco and numpy not found: no Python comparison; `pip install mujoco==3.17.0`)"
        );
    }
}
