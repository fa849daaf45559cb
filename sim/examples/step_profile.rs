//! Where a simulated episode's time goes, and how MuJoCo's own C loop and Python MuJoCo compare
//! on the same work.
//!
//! For each task it runs one episode at the middle of its action space and prints
//! MuJoCo's own timers per physics step. Then it exports the compiled scene (MJB), the settled
//! state and the servo reference of every physics step, and replays that episode four ways:
//! MuJoCo's bare step loop in C (a program compiled here against the same library, where `cc`
//! works), the same loop in Rust, the Rust loop with this crate's contact recorder (what an
//! episode's physics is), and, where `PYTHON -c "import mujoco"` works, Python MuJoCo doing the
//! recorder's per-contact work (`mj_contactForce`, two `mj_objectVelocity`) in the plain loop a
//! Python user would write. Every replay steps the full 4 s recording, best of five.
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

/// MuJoCo's step loop in C, as MuJoCo's own `testspeed` sample runs it: load the MJB, set the
/// state, then `mj_step` with each step's servo reference; prints the best of five in ms.
const C_REPLAY: &str = r#"
#include <mujoco/mujoco.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double *load(const char *dir, const char *name, long *n) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  FILE *f = fopen(path, "rb");
  if (!f) { perror(path); exit(1); }
  fseek(f, 0, SEEK_END); *n = ftell(f) / 8; fseek(f, 0, SEEK_SET);
  double *v = malloc(*n * 8);
  if (fread(v, 8, *n, f) != (size_t)*n) { perror(path); exit(1); }
  fclose(f);
  return v;
}
int main(int argc, char **argv) {
  char path[4096];
  snprintf(path, sizeof path, "%s/scene.mjb", argv[1]);
  mjModel *m = mj_loadModel(path, NULL);
  if (!m) { fprintf(stderr, "cannot load %s\n", path); return 1; }
  mjData *d = mj_makeData(m);
  long nq, nv, nc;
  double *qpos = load(argv[1], "qpos.f64", &nq), *qvel = load(argv[1], "qvel.f64", &nv);
  double *ctrl = load(argv[1], "ctrl.f64", &nc);
  long steps = nc / m->nu;
  double best = 1e30;
  for (int r = 0; r < 5; r++) {
    mju_copy(d->qpos, qpos, m->nq); mju_copy(d->qvel, qvel, m->nv); d->time = 0;
    mj_forward(m, d);
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long k = 0; k < steps; k++) {
      mju_copy(d->ctrl, ctrl + k * m->nu, m->nu);
      mj_step(m, d);
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    double ms = (b.tv_sec - a.tv_sec) * 1e3 + (b.tv_nsec - a.tv_nsec) * 1e-6;
    if (ms < best) best = ms;
  }
  printf("%f\n", best);
  return 0;
}
"#;

/// Compiles [`C_REPLAY`] against the MuJoCo library this crate links (the directory cargo's
/// `MUJOCO_DYNAMIC_LINK_DIR` named at build time, its headers beside it); `None` without `cc`.
fn build_c_replay(out: &Path) -> Option<std::path::PathBuf> {
    let lib = Path::new(option_env!("MUJOCO_DYNAMIC_LINK_DIR")?);
    let include = lib.parent()?.join("include");
    let source = out.join("replay.c");
    let binary = out.join("replay");
    std::fs::write(&source, C_REPLAY).ok()?;
    let built = Command::new("cc")
        .args(["-O2", "-o"])
        .arg(&binary)
        .arg(&source)
        .arg(format!("-I{}", include.display()))
        .arg(format!("-L{}", lib.display()))
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-lmujoco")
        .output()
        .ok()?;
    if !built.status.success() {
        eprintln!("cc: {}", String::from_utf8_lossy(&built.stderr));
        return None;
    }
    Some(binary)
}

/// Runs `program` with `args`, reading the numbers it prints.
fn numbers(program: &mut Command) -> Vec<f64> {
    program.output().map_or_else(
        |_| Vec::new(),
        |o| {
            String::from_utf8_lossy(&o.stdout)
                .split_whitespace()
                .filter_map(|v| v.parse().ok())
                .collect()
        },
    )
}

fn main() {
    let python = std::env::args().nth(1).unwrap_or_else(|| "python3".into());
    let have_python = Command::new(&python)
        .args(["-c", "import mujoco, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    let out = std::env::temp_dir().join("aurl-step-profile");
    std::fs::create_dir_all(&out).expect("temp dir");
    let c_replay = build_c_replay(&out);
    let mut backend = SimBackend::new(SimConfig {
        stop_when_still: false,
        ..SimConfig::default()
    });
    println!(
        "| task | MuJoCo step, us | collision | constraint solver | the rest | contact points | C step loop | Rust step loop | Rust, recorded | recorded / C | Python, per contact | contacts (Rust/Python) | Python / Rust recorded |"
    );
    println!("|{}", "---|".repeat(13));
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

        let mut replay = MjData::new(&model);
        let mut recorder = ContactRecorder::new(&model);
        let mut rust_contacts = 0;
        let mut rust_replay = |record: bool| {
            let mut best = f64::INFINITY;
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
                    if record {
                        recorder.record(&replay, time);
                    }
                }
                if record {
                    rust_contacts = recorder.finish().samples.len();
                }
                best = best.min(start.elapsed().as_secs_f64() * 1e3);
            }
            best
        };
        let bare_ms = rust_replay(false);
        let recorded_ms = rust_replay(true);
        let c_ms = c_replay
            .as_ref()
            .and_then(|program| numbers(Command::new(program).arg(&dir)).first().copied())
            .unwrap_or(f64::NAN);
        let python = if have_python {
            numbers(Command::new(&python).arg("-c").arg(PYTHON_REPLAY).arg(&dir))
        } else {
            Vec::new()
        };
        let py_ms = python.first().copied().unwrap_or(f64::NAN);
        let py_n = python.get(1).map_or(0, |n| *n as usize);
        println!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {} | {:.1} ms | {:.1} ms | {:.1} ms | {:.2} | {:.1} ms | {}/{} | {:.1}x |",
            spec.name,
            step_us,
            collision,
            solver,
            smooth,
            contacts,
            c_ms,
            bare_ms,
            recorded_ms,
            recorded_ms / c_ms,
            py_ms,
            rust_contacts,
            py_n,
            py_ms / recorded_ms
        );
    }
    if c_replay.is_none() {
        println!("(cc could not build the C replay: no C comparison)");
    }
    if !have_python {
        println!(
            "({python} with mujoco and numpy not found: no Python comparison; `pip install mujoco==3.17.0`)"
        );
    }
}
