"""How MuJoCo's own solver and integrator options change the cost of an exported episode.

Replays the scene, settled state and servo reference that
`cargo run --release -p aurl-sim --example step_profile` leaves in
`$TMPDIR/aurl-step-profile/<task>/`, in Python MuJoCo (mujoco==3.17.0, numpy), best of 3, with
the scene's own options and with each alternative; prints each one's time as a fraction of the
scene's own, and how far the final joint positions moved (a different trajectory, not only a
different cost, where it is large).

    python3 benches/mujoco_options_reference.py $TMPDIR/aurl-step-profile/striking-horizontal
"""

import sys
import time

import mujoco
import numpy as np


def replay(folder, tweak):
    m = mujoco.MjModel.from_binary_path(folder + "/scene.mjb")
    tweak(m)
    d = mujoco.MjData(m)
    qpos = np.fromfile(folder + "/qpos.f64", dtype="<f8")
    qvel = np.fromfile(folder + "/qvel.f64", dtype="<f8")
    ctrl = np.fromfile(folder + "/ctrl.f64", dtype="<f8").reshape(-1, m.nu)
    best = float("inf")
    for _ in range(3):
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        d.time = 0.0
        mujoco.mj_forward(m, d)
        start = time.perf_counter()
        for k in range(ctrl.shape[0]):
            d.ctrl[:] = ctrl[k]
            mujoco.mj_step(m, d)
        best = min(best, time.perf_counter() - start)
    return best * 1e3, d.qpos.copy()


def option(**values):
    def tweak(m):
        for name, value in values.items():
            setattr(m.opt, name, value)
    return tweak


def flag(field, bit):
    return lambda m: setattr(m.opt, field, getattr(m.opt, field) | bit)


ALTERNATIVES = {
    "CG solver": option(solver=mujoco.mjtSolver.mjSOL_CG),
    "PGS solver": option(solver=mujoco.mjtSolver.mjSOL_PGS),
    "Euler integrator": option(integrator=mujoco.mjtIntegrator.mjINT_EULER),
    "10 solver iterations": option(iterations=10),
    "tolerance 1e-6": option(tolerance=1e-6),
    "islands off": flag("disableflags", mujoco.mjtDisableBit.mjDSBL_ISLAND),
    "dense Jacobians": option(jacobian=0),
    "sparse Jacobians": option(jacobian=1),
    "no contacts (not the physics)": flag("disableflags", mujoco.mjtDisableBit.mjDSBL_CONTACT),
    "no constraints (not the physics)": flag(
        "disableflags", mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    ),
}


def main():
    folder = sys.argv[1]
    own, q_own = replay(folder, lambda m: None)
    print(f"{folder}: the scene's own options {own:.1f} ms")
    for name, tweak in ALTERNATIVES.items():
        ms, q = replay(folder, tweak)
        print(f"{name:34s} {ms / own:5.2f}  final qpos moved {np.abs(q - q_own).max():.2e}")


if __name__ == "__main__":
    main()
