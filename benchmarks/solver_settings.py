"""Pick MJX solver settings for CyberDog2 by measurement: speed vs. accuracy on this CPU.

Run: ``python benchmarks/solver_settings.py`` (about 4 minutes on 2 shared CPU cores; 5 MJX jits).

Scenario: the flat scene, the robot rising from the "sit" pose (base z 0.135, feet just
touching) to the default pose under the reference PD servos, 1 s = 200 physics steps, a
contact-rich, dynamic motion (feet take the load, trunk rises 11 cm). Every setting is
compared to a reference solved with C MuJoCo, Newton, 100 iterations, 50 line-search
iterations, elliptic cone, implicitfast (float64):

- ``dz_mm``: |trunk height - reference| at t = 1 s;
- ``dq``: max |joint angle - reference| at t = 1 s (rad);
- ``pen_mm``: largest foot penetration into the floor over the run;
- ``C/MJX us``: wall time per physics step, C MuJoCo (1 env) and MJX (jit of a vmapped
  ``lax.scan`` over 4 substeps, batch 64, per env-step, min of 3 runs).

MJX timings are compile-excluded; the MJX accuracy columns are measured on the MJX
rollout itself (float32). Settings not timed in MJX (to keep the run short) show "-".
"""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from symmrl.envs.robots import cyberdog2 as cd

STEPS = 200
BATCH = 64
START_Z = 0.135


@dataclasses.dataclass(frozen=True)
class Setting:
    solver: str = "Newton"
    iterations: int = 4
    ls_iterations: int = 6
    cone: str = "pyramidal"
    integrator: str = "implicitfast"
    mjx: bool = True  # also time it in MJX

    @property
    def label(self) -> str:
        return (f"{self.solver:6s} it={self.iterations:<3d} ls={self.ls_iterations:<3d} "
                f"{self.cone:9s} {self.integrator}")


SETTINGS = (
    Setting(iterations=1, ls_iterations=4),
    Setting(iterations=2, ls_iterations=4),
    Setting(iterations=4, ls_iterations=6),
    Setting(iterations=4, ls_iterations=10, mjx=False),
    Setting(solver="CG", iterations=4, ls_iterations=6, mjx=False),
    Setting(solver="CG", iterations=10, ls_iterations=10, mjx=False),
    Setting(iterations=2, ls_iterations=4, cone="elliptic"),
    Setting(iterations=4, ls_iterations=6, integrator="Euler", mjx=False),
)
REFERENCE = Setting(iterations=100, ls_iterations=50, cone="elliptic", mjx=False)


def make_model(s: Setting) -> mujoco.MjModel:
    m = cd.CYBERDOG2.load_model("flat")
    m.opt.solver = getattr(mujoco.mjtSolver, f"mjSOL_{s.solver.upper()}")
    m.opt.iterations, m.opt.ls_iterations = s.iterations, s.ls_iterations
    m.opt.cone = getattr(mujoco.mjtCone, f"mjCONE_{s.cone.upper()}")
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{s.integrator.upper()}")
    return m


def initial_state(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    d.qpos[2], d.qpos[7:] = START_Z, cd.SIT_ANGLES
    d.ctrl[:] = cd.DEFAULT_ANGLES
    return d


def foot_penetration(m, xpos_feet_z) -> float:
    return float(max(0.0, -(np.min(xpos_feet_z) - cd.FOOT_RADIUS)))


def run_c(s: Setting) -> dict:
    m = make_model(s)
    d = initial_state(m)
    feet = [m.site(n).id for n in cd.FOOT_NAMES]
    pen, t0 = 0.0, time.perf_counter()
    for _ in range(STEPS):
        mujoco.mj_step(m, d)
        pen = max(pen, foot_penetration(m, d.site_xpos[feet, 2]))
    us = (time.perf_counter() - t0) / STEPS * 1e6
    ok = bool(np.all(np.isfinite(d.qpos)) and np.abs(d.qvel).max() < 50)
    return {"z": d.qpos[2], "q": d.qpos[7:].copy(), "pen": pen, "c_us": us, "ok": ok}


def run_mjx(s: Setting) -> dict:
    m = make_model(s)
    mx = mjx.put_model(m)
    d0 = mjx.put_data(m, initial_state(m))
    feet = jnp.array([m.site(n).id for n in cd.FOOT_NAMES])

    def policy_step(d, _):
        def sub(d, _):
            d = mjx.step(mx, d)
            return d, d.site_xpos[feet, 2]
        return jax.lax.scan(sub, d, None, length=cd.N_SUBSTEPS)

    @jax.jit
    def rollout(d, n_policy_steps):
        del n_policy_steps
        return jax.lax.scan(jax.vmap(policy_step), d, None, length=STEPS // cd.N_SUBSTEPS)

    batch = jax.tree.map(lambda x: jnp.broadcast_to(x, (BATCH,) + x.shape), d0)
    t0 = time.perf_counter()
    out, feet_z = jax.block_until_ready(rollout(batch, 0))
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(3):  # min of 3: the CPU is shared, timings are noisy
        t0 = time.perf_counter()
        out, feet_z = jax.block_until_ready(rollout(batch, 0))
        times.append(time.perf_counter() - t0)
    us = min(times) / (STEPS * BATCH) * 1e6
    return {"z": float(out.qpos[0, 2]), "q": np.asarray(out.qpos[0, 7:]),
            "pen": foot_penetration(m, np.asarray(feet_z[:, 0])), "mjx_us": us,
            "compile_s": compile_s}


def main() -> None:
    ref = run_c(REFERENCE)
    print(f"reference ({REFERENCE.label}): trunk z {ref['z']:.4f} m, "
          f"max foot penetration {ref['pen'] * 1e3:.2f} mm")
    header = (f"| {'setting':44s} | C dz_mm | C dq  | C pen_mm | C us | MJX dz_mm | MJX dq | "
              f"MJX pen_mm | MJX us/env-step | compile s |")
    print(header)
    print("|" + "|".join("-" * (len(c)) for c in header.split("|")[1:-1]) + "|")
    for s in SETTINGS:
        c = run_c(s)
        row = (f"| {s.label:44s} | {abs(c['z'] - ref['z']) * 1e3:7.2f} | "
               f"{np.abs(c['q'] - ref['q']).max():5.3f} | {c['pen'] * 1e3:8.2f} | "
               f"{c['c_us']:4.0f} |")
        if not c["ok"]:
            row = f"| {s.label:44s} | unstable (|qdot| > 50 rad/s or NaN) |"
        if s.mjx and c["ok"]:
            r = run_mjx(s)
            row += (f" {abs(r['z'] - ref['z']) * 1e3:9.2f} | {np.abs(r['q'] - ref['q']).max():6.3f} |"
                    f" {r['pen'] * 1e3:10.2f} | {r['mjx_us']:15.1f} | {r['compile_s']:9.1f} |")
        elif c["ok"]:
            row += "         - |      - |          - |               - |         - |"
        print(row, flush=True)


if __name__ == "__main__":
    main()
