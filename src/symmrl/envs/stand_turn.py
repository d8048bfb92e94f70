"""The stand_turn task (spec §3.2): CyberDog2 stands up on its rear legs and turns to
commanded headings. Registered as ``"stand_turn"`` (``symmrl.envs.make``).

Actor frame (47; 3 frames = 141 via `ObsHistory`) and critic extras (35; 176 in all)
are declared in `symmrl.envs.stand_turn_obs` as named terms with their mirror
representations. Shared machinery
(delayed PD loop, contacts, DR) lives in `symmrl.envs.legged`, the reward terms and
curriculum in `symmrl.envs.rewards`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from symmrl.envs import legged as lg
from symmrl.envs import rewards as rw
from symmrl.envs import stand_turn_obs as sto
from symmrl.envs.base import Env, State
from symmrl.envs.robots import cyberdog2 as cd2
from symmrl.envs.stand_turn_obs import (
    ALLOWED_INITIAL,
    CONTACT_BODIES,
    EXTRAS_SPEC,
    FRAME_SPEC,
    TERMINATE_BODIES,
)
from symmrl.symmetry import MDPSymmetry, SignedPerm, quadruped_joints

__all__ = ["EXTRAS_SPEC", "FRAME_SPEC", "StandTurn", "StandTurnConfig", "make_env"]

_f = lambda default, doc: dataclasses.field(default=default, metadata={"doc": doc})

REWARD_SCALES = {
    "feet_slip": -0.4, "feet_clearance_cmd_linear": -300.0, "collision": -2.0,
    "torque_limits": -0.01, "tracking_lin_vel": 0.6, "tracking_ang_vel": 0.25,
    "rear_air": -0.5, "action_rate": -0.03, "action_q_diff": -1.0, "dof_vel": -1e-4,
    "dof_acc": -2.5e-7, "dof_pos_limits": -10.0, "upright": 1.0, "lift_up_linear": 0.5,
    "foot_shift": -50.0,
}


SOLVER_CONTACTS = ("all", "support")
SOLVERS = ("Newton", "CG")
PHYSICS = {
    # the MJCF's <option> (Newton, 2 iterations), every robot-floor contact solved, no
    # rotor inertia: the reference's physics as far as MuJoCo can follow PhysX
    "reference": {"solver_contacts": "all"},
    # 2.4x the reference's speed on an H100 (docs/deviations.md §27). The rotor inertia
    # changes the dynamics: policies trained here fall far more often in "reference"
    "fast": {"solver": "CG", "solver_iterations": 1, "armature": 0.005,
             "solver_contacts": "support"},
}
"""Physics profiles: defaults for the solver fields of `StandTurnConfig` left at None."""
_PHYSICS_FIELDS = ("solver_contacts", "solver_iterations", "ls_iterations", "solver",
                   "armature")
SUPPORT_BODIES = ("FL_foot", "FR_foot", "RL_foot", "RR_foot", "RL_calf", "RR_calf")
"""Bodies whose floor contacts stay in the solver with ``solver_contacts="support"``."""
GEOMETRIC_FORCE = 10.0
"""The contact-force norm (N) a geometrically detected contact stands for: above the
0.1 N penalty and 1 N termination thresholds."""


@dataclasses.dataclass(frozen=True)
class StandTurnConfig:
    """stand_turn settings; defaults are the SymmLoco reference values (spec §2, §3.2)."""

    episode_length: int = _f(1000, "policy steps per episode (20 s); timeout = truncation")
    history_length: int = _f(3, "stacked actor frames")
    eval_turn: float | None = _f(None, "test mode: vx = vy = 0, heading = initial + this, "
                                 "never resampled; curricula and pushes off")
    init_clock: float = _f(0.0, "gait clock (phase in [0, 1)) at every episode start; the "
                           "reference's 0. The mirror image of phase g is g + 0.5")
    push: bool = _f(True, "push all envs every push_interval steps")
    push_interval: int = _f(250, "steps between pushes")
    push_vel: float = _f(0.2, "push: v_xy += U(±push_vel), m/s")
    curriculum: bool = _f(True, "reward and command curricula")
    cl_init: float = _f(0.6, "initial factor of the negative reward scales")
    cl_step: float = _f(0.2, "reward-curriculum increment")
    widen_vy: bool = _f(False, "command curriculum widens vy too (reference quirk)")
    heading_range: float = _f(math.pi / 2, "heading command = current + U(±this), rad")
    vx_range: float = _f(0.3, "initial |vx| command range, m/s")
    max_curriculum: float = _f(1.0, "command-curriculum limit of |vx|, |vy|")
    resample_steps: int = _f(500, "command resampling period, steps (10 s)")
    upright_vec: tuple[float, float, float] = _f((0.2, 0.0, 1.0), "target body x-axis")
    base_z: float = _f(cd2.SIT_BASE_HEIGHT, "initial base height, m")
    dr: lg.DRConfig = _f(lg.DRConfig(), "domain-randomization ranges")
    physics: str = _f(
        "reference", "physics profile (PHYSICS): 'reference', or 'fast' (CG 1 iteration, "
        "armature 0.005, support contacts; 2.4x faster, other dynamics). The solver "
        "fields below override it where set")
    solver_contacts: str | None = _f(
        None, "None: the profile's. 'all': every robot-floor contact is solved (reference). 'support': only "
        "the feet and rear knees are; trunk, head, thigh and front-knee contacts are found "
        "geometrically (lg.floor_distance < 0) for terminations, penalties and the critic's "
        "flags, and those geoms pass through the floor (23 -> 6 solver contacts)")
    solver_iterations: int | None = _f(
        None, "Newton iterations per physics step; None: the profile's, else the MJCF's <option> (2)")
    ls_iterations: int | None = _f(
        None, "line-search iterations per Newton iteration; None: the profile's, else the MJCF's <option> (4)")
    solver: str | None = _f(
        None, "constraint solver, 'Newton' or 'CG' (no Cholesky factorisation, cheaper "
        "iterations); None: the profile's, else the MJCF's <option> (Newton)")
    armature: float | None = _f(
        None, "rotor inertia added to every leg joint, kg m^2 (not in the URDF or the "
        "reference: Isaac Gym's default is 0); None: the profile's, else the MJCF's (0). "
        "0.005, Playground Go1's value, lets one iteration come to rest (assets/mjcf/cyberdog2/README.md)")

    def __post_init__(self):
        if self.physics not in PHYSICS:
            raise ValueError(f"physics must be one of {tuple(PHYSICS)}, got {self.physics!r}")
        if self.solver_contacts is not None and self.solver_contacts not in SOLVER_CONTACTS:
            raise ValueError(f"solver_contacts must be None or one of {SOLVER_CONTACTS}, got "
                             f"{self.solver_contacts!r}")
        if self.solver is not None and self.solver not in SOLVERS:
            raise ValueError(f"solver must be None or one of {SOLVERS}, got {self.solver!r}")
        if self.armature is not None and not self.armature >= 0.0:
            raise ValueError(f"armature must be None or >= 0, got {self.armature!r}")
        for name in ("solver_iterations", "ls_iterations"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ValueError(f"{name} must be None or >= 1, got {v}")

    def solver_settings(self) -> dict[str, Any]:
        """The solver fields in effect: each set field, else the physics profile's value,
        else None (the MJCF's)."""
        profile = PHYSICS[self.physics]
        return {k: getattr(self, k) if getattr(self, k) is not None else profile.get(k)
                for k in _PHYSICS_FIELDS}


def _geometric_contacts(mj, ids: lg.RobotIds) -> tuple[np.ndarray, np.ndarray]:
    """Robot collision geoms outside `SUPPORT_BODIES` and their `lg.TRACKED_NAMES` rows."""
    floor = mj.geom(int(ids.floor))
    if floor.pos[2] != 0 or not np.allclose(floor.quat, [1, 0, 0, 0]):
        raise ValueError("solver_contacts='support' needs a horizontal floor plane at z = 0")
    support = {mj.body(n).id for n in SUPPORT_BODIES}
    geoms = [g for g in range(mj.ngeom)
             if mj.geom_conaffinity[g] > 0 and mj.geom_bodyid[g] > 0
             and mj.geom_bodyid[g] not in support]
    rows = [int(np.flatnonzero(ids.tracked == mj.geom_bodyid[g])[0]) for g in geoms]
    return np.array(geoms), np.array(rows)


class StandTurn(Env):
    """Stand up on the rear legs and turn to the commanded heading (pure, unbatched)."""

    def __init__(self, config: StandTurnConfig = StandTurnConfig(), *, randomize: bool = True):
        self.config = config
        self.randomize = randomize
        mj = cd2.load_model("flat")
        self.ids = lg.robot_ids(mj)
        nominal = jax.tree.map(np.asarray, lg.sample_dr(jax.random.PRNGKey(0), config.dr, False))
        # MJX decides statically which dofs get frictionloss rows: make them all nonzero.
        mj.dof_frictionloss[self.ids.dadr] = nominal["frictionloss"]
        mj.dof_damping[self.ids.dadr] = nominal["damping"]
        self._geo_geoms = self._geo_rows = None
        phys = config.solver_settings()
        if phys["solver_contacts"] == "support":
            self._geo_geoms, self._geo_rows = _geometric_contacts(mj, self.ids)
            mj.geom_conaffinity[self._geo_geoms] = 0
        if phys["armature"] is not None:
            mj.dof_armature[self.ids.dadr] = phys["armature"]
        if phys["solver_iterations"] is not None:
            mj.opt.iterations = phys["solver_iterations"]
        if phys["ls_iterations"] is not None:
            mj.opt.ls_iterations = phys["ls_iterations"]
        if phys["solver"] is not None:
            mj.opt.solver = getattr(mujoco.mjtSolver, f"mjSOL_{phys['solver'].upper()}")
        self.mj_model = mj
        self.mjx_model = mjx.put_model(mj)
        self._nominal_model = lg.apply_dr(self.mjx_model, self.ids, nominal,
                                          config.dr.floor_friction)
        self._data0 = mjx.make_data(self.mjx_model)
        self._qpos0 = np.zeros(mj.nq)
        self._qpos0[2], self._qpos0[3] = config.base_z, 1.0
        self._contact_idx = lg.tracked_index(CONTACT_BODIES)
        self._term_idx = lg.tracked_index(TERMINATE_BODIES)
        self._allowed_idx = lg.tracked_index(ALLOWED_INITIAL)
        self._rear_calf_idx = lg.tracked_index(("RL_calf", "RR_calf"))
        self._rear_foot_idx = lg.tracked_index(("RL_foot", "RR_foot"))
        self.dt = cd2.CTRL_DT
        self._test = config.eval_turn is not None
        self._noise = randomize and not self._test
        self._push = randomize and config.push and not self._test
        self._curriculum = config.curriculum and not self._test

    # ------------------------------------------------------------------ contract
    obs_spec = FRAME_SPEC
    critic_extras_spec = EXTRAS_SPEC
    obs_size = property(lambda self: FRAME_SPEC.size)
    critic_obs_size = property(lambda self: FRAME_SPEC.size + EXTRAS_SPEC.size)
    action_size = property(lambda self: cd2.NUM_JOINTS)
    episode_length = property(lambda self: self.config.episode_length)
    history_length = property(lambda self: self.config.history_length)

    @property
    def symmetry(self) -> MDPSymmetry:
        frame = FRAME_SPEC.rep
        return MDPSymmetry(frame, frame.concat(EXTRAS_SPEC.rep), quadruped_joints())

    def model(self, info: dict) -> mjx.Model:
        """This env's model: DR parameters written in (the nominal model when off)."""
        if not self.randomize:
            return self._nominal_model
        return lg.apply_dr(self.mjx_model, self.ids, info["dr"], self.config.dr.floor_friction)

    # ------------------------------------------------------------------ commands
    def _sample_cmd(self, u, h, cmd_range):
        """From ``u[3]`` ~ U(0, 1): heading = h + U(±range) (or + eval_turn); vx, vy
        uniform in the command ranges, vx rounded to 0.1 (``u[1:]`` kept for re-derivation)."""
        uv = u[1:3]
        if self._test:
            return {"heading": lg.wrap_angle(h + self.config.eval_turn), "u": uv,
                    "vx": jnp.zeros((), u.dtype), "vy": jnp.zeros((), u.dtype)}
        r = self.config.heading_range
        hc = lg.wrap_angle(h + r * (2.0 * u[0] - 1.0))
        return {"heading": hc, "u": uv, **self._vel_from_u(uv, cmd_range)}

    def _vel_from_u(self, u, cmd_range):
        if self._test:
            return {"vx": jnp.zeros(()), "vy": jnp.zeros(())}
        v = cmd_range[0::2] + u * (cmd_range[1::2] - cmd_range[0::2])
        # the reference discretizes vx only (``commands[:, 0:1]``); vy stays continuous
        return {"vx": jnp.round(v[0] * 10.0) / 10.0, "vy": v[1]}

    # ------------------------------------------------------------------ observation
    def observe(self, data, info) -> tuple[jax.Array, jax.Array]:
        """Noise-free (frame [47], extras [35]) from qpos/qvel and info (no forward)."""
        return sto.observe(data, info, self.ids)

    def _noisy(self, u, frame):
        """Adds the obs noise U(±scale) from ``u[47]`` ~ U(0, 1) (none when off)."""
        if not self._noise:
            return frame
        return frame + (2.0 * u - 1.0) * jnp.asarray(sto.NOISE_SCALE, frame.dtype)

    # ------------------------------------------------------------------ reset
    def reset(self, key: jax.Array) -> State:
        """A fresh episode. Cheap (runs for every env every step under auto-reset): one
        uniform draw for q, q̇, motor gains, command and noise; ``data`` is a cached
        `mjx.make_data` template with qpos, qvel replaced; no `mjx.forward`."""
        k_info, k_dr, k_u = jax.random.split(key, 3)
        cfg, nv = self.config, self.mj_model.nv
        u = jax.random.uniform(k_u, (12 + nv + lg.MOTOR_UNIFORMS + 3 + FRAME_SPEC.size,))
        u_q, u_qd, u_motor, u_cmd, u_noise = jnp.split(
            u, np.cumsum([12, nv, lg.MOTOR_UNIFORMS, 3]))
        q = jnp.asarray(cd2.SIT_ANGLES) + 0.1 * (2.0 * u_q - 1.0)
        qpos = jnp.asarray(self._qpos0).at[self.ids.qadr].set(q)
        qvel = 0.1 * (2.0 * u_qd - 1.0)
        data = self._data0.replace(qpos=qpos, qvel=qvel)
        shared = {"step": jnp.zeros((), jnp.int32),
                  "cl": jnp.asarray(cfg.cl_init if self._curriculum else 1.0, float),
                  "cmd_range": jnp.array([-cfg.vx_range, cfg.vx_range, 0.0, 0.0])}
        info = {
            "key": k_info, "t": jnp.zeros((), jnp.int32),
            "clock": jnp.asarray(cfg.init_clock % 1.0, lg.default_float()),
            "dr": lg.sample_dr(k_dr, cfg.dr, self.randomize),
            "motor": lg.motor_from_uniform(u_motor, cfg.dr, self.randomize),
            "shared": shared,
            "cmd": self._sample_cmd(u_cmd, lg.heading(qpos[3:7]), shared["cmd_range"]),
            "last_action": jnp.zeros(12), "last_qvel": qvel[self.ids.dadr],
            "delay": lg.init_delay(q), "feet_z": jnp.zeros(4), "feet_init": jnp.zeros((4, 3)),
            "contacts": jnp.zeros(len(CONTACT_BODIES)),
            "ep_track_lin": jnp.zeros(()), "final_track_lin": jnp.zeros(()),
        }
        frame, extras = self.observe(data, info)
        frame = self._noisy(u_noise, frame)
        metrics = {f"reward/{k}": jnp.zeros(()) for k in REWARD_SCALES}
        metrics.update({k: jnp.zeros(()) for k in (*_EVAL_KEYS, *_TERM_KEYS)})
        return State(data=data, obs=frame, critic_obs=jnp.concatenate([frame, extras]),
                     reward=jnp.zeros(()), terminated=jnp.zeros(()), truncated=jnp.zeros(()),
                     info=info, metrics=metrics)

    def carry_over(self, old: State, new: State) -> State:
        """Keeps DR and shared state; re-derives vx, vy from the carried command ranges.

        Physics: the fresh state takes the reset's *input* fields of ``data``
        (`DATA_INPUTS`: qpos, qvel, qacc_warmstart, ctrl, time, ...) and keeps the
        finished state's derived fields (xpos, efc_*, contacts, ...). ``mjx.step``
        recomputes every derived field before reading it, so the dynamics are those of
        the pure reset; but auto-reset's ``where`` over ``data`` then reduces to the
        input fields (XLA folds ``select(p, x, x)``), instead of ~80 arrays per env.
        """
        data = old.data.replace(**{k: getattr(new.data, k) for k in DATA_INPUTS})
        new = new.replace(data=data)
        info = {**new.info, "dr": old.info["dr"], "shared": old.info["shared"],
                "final_track_lin": old.info["ep_track_lin"]}
        info["cmd"] = {**new.info["cmd"],
                       **self._vel_from_u(new.info["cmd"]["u"], info["shared"]["cmd_range"])}
        frame, extras = self.observe(new.data, info)
        # works on wrapped states too: the newest frame is the last one
        sl = FRAME_SPEC.slice("command")
        off = new.obs.shape[-1] - FRAME_SPEC.size
        obs = new.obs.at[off + sl.start:off + sl.stop].set(frame[sl])
        return new.replace(info=info, obs=obs,
                           critic_obs=jnp.concatenate([obs, extras]))

    # ------------------------------------------------------------------ step
    def step(self, state: State, action: jax.Array) -> State:
        cfg, ids, info = self.config, self.ids, state.info
        a = jnp.clip(action, -100.0, 100.0)
        q_pre = state.data.qpos[ids.qadr]
        model = self.model(info)
        data, delay, feet_z, aux = lg.physics_step(
            model, state.data, a, info["delay"], info["motor"], info["feet_z"], ids,
            cd2.N_SUBSTEPS)
        key, k_u = jax.random.split(info["key"])
        u_cmd, u_push, u_noise = jnp.split(jax.random.uniform(k_u, (5 + FRAME_SPEC.size,)),
                                           [3, 5])
        t = info["t"] + 1
        shared = {**info["shared"], "step": info["shared"]["step"] + 1}
        clock = jnp.mod(info["clock"] + 2.5 * self.dt, 1.0)
        qpos, qvel = data.qpos, data.qvel
        quat, q, qd = qpos[3:7], qpos[ids.qadr], qvel[ids.dadr]
        h = lg.heading(quat)
        cmd = info["cmd"]
        if not self._test:
            resample = t % cfg.resample_steps == 0
            new = self._sample_cmd(u_cmd, h, shared["cmd_range"])
            cmd = jax.tree.map(lambda n, o: jnp.where(resample, n, o), new, cmd)

        # contacts (last substep) and feet (positions at the start of the last substep)
        force = lg.contact_forces(model, data, ids)
        fnorm = jnp.linalg.norm(force, axis=-1)
        if self._geo_geoms is not None:
            dist = lg.floor_distance(self.mj_model, self._geo_geoms, data.geom_xpos,
                                     data.geom_xmat)
            hit = jnp.where(dist < 0, GEOMETRIC_FORCE, 0.0).astype(fnorm.dtype)
            fnorm = fnorm.at[self._geo_rows].max(hit)
        contacts = (fnorm[self._contact_idx] > 0.1).astype(fnorm.dtype)
        feet = data.xpos[ids.feet]
        cvel = data.cvel[ids.feet]
        off = feet - data.subtree_com[ids.trunk]
        foot_v = cvel[:, 3:] - jnp.cross(off, cvel[:, :3])
        feet_init = jnp.where(t == 1, feet, info["feet_init"])

        # terminations
        touch = jnp.any(fnorm[self._term_idx] > 1.0)
        allowed = (t <= 30) & jnp.any(fnorm[self._allowed_idx] > 1.0)
        margin = 5.0 * math.pi / 180.0
        near_limit = jnp.any((q < cd2.JOINT_LOWER + margin) | (q > cd2.JOINT_UPPER - margin))
        early = (t > 3) & (t <= 30)
        stand_air = early & jnp.any(feet[2:, 2] > 0.06)
        abrupt = early & jnp.any(jnp.abs(q - q_pre) > 0.3)
        causes = {"contact": touch & ~allowed, "joint_limit": near_limit & (t > 3),
                  "stand_air": stand_air, "abrupt": abrupt}
        terminated = jnp.any(jnp.stack(list(causes.values())))

        # rewards
        c = lg.upright_cos(quat, cfg.upright_vec)
        z = qpos[2]
        gate = (c > 0.9) * (jnp.clip(z, 0.25, 0.35) - 0.25) / 0.1
        v_yaw = lg.quat_rotate_inv(lg.yaw_quat(quat), qvel[0:3])
        err_h = lg.wrap_angle(cmd["heading"] - h)
        raw = {
            "feet_slip": rw.r_feet_slip(foot_v[:, :2], cvel[:, 2], feet[:, 2]),
            "feet_clearance_cmd_linear": rw.r_feet_clearance(
                feet[2:, 2], jnp.stack([clock, clock + 0.5]), t),
            "collision": rw.r_collision(contacts, t),
            "torque_limits": rw.r_torque_limits(aux["tau"]),
            "tracking_lin_vel": jnp.exp(-((cmd["vx"] - v_yaw[0]) ** 2
                                          + (cmd["vy"] - v_yaw[1]) ** 2) / 0.05) * gate,
            "tracking_ang_vel": jnp.exp(-((err_h / jnp.pi) ** 2) / 0.05) * gate,
            "rear_air": rw.r_rear_air(force[self._rear_foot_idx, 2],
                                      force[self._rear_calf_idx, 2]),
            "action_rate": rw.r_action_rate(a, info["last_action"]),
            "action_q_diff": rw.r_action_q_diff(a, q_pre, t),
            "dof_vel": rw.r_dof_vel(qd),
            "dof_acc": rw.r_dof_acc(qd, info["last_qvel"], self.dt),
            "dof_pos_limits": rw.r_dof_pos_limits(q),
            "upright": rw.r_upright(c),
            "lift_up_linear": rw.r_lift_up_linear(z),
            "foot_shift": rw.r_foot_shift(feet, feet_init, t),
        }
        scales = rw.curriculum_scales(REWARD_SCALES, shared["cl"])
        terms = {k: v * scales[k] * self.dt for k, v in raw.items()}
        reward = jnp.maximum(sum(terms.values()), 0.0)
        metrics = {f"reward/{k}": v for k, v in terms.items()}
        metrics.update({
            "eval/heading_error": jnp.abs(err_h), "eval/pos_power": aux["pos_power"],
            "eval/speed_xy": jnp.linalg.norm(qvel[0:2]),
            "eval/upright": (c > 0.9).astype(c.dtype), "eval/rear_height": z,
        })
        metrics.update({f"term/{k}": v.astype(reward.dtype) for k, v in causes.items()})

        ep_lin = jnp.where(t == 1, 0.0, info["ep_track_lin"]) + terms["tracking_lin_vel"]
        new_info = {
            **info, "key": key, "t": t, "clock": clock, "shared": shared, "cmd": cmd,
            "last_action": a, "last_qvel": qd, "delay": delay, "feet_z": feet_z,
            "feet_init": feet_init, "contacts": contacts, "ep_track_lin": ep_lin,
            "final_track_lin": ep_lin,
        }
        frame, extras = self.observe(data, new_info)
        frame = self._noisy(u_noise, frame)
        if self._push:
            kick = shared["step"] % cfg.push_interval == 0
            data = data.replace(qvel=jnp.where(kick, lg.push(u_push, qvel, cfg.push_vel), qvel))
        return state.replace(
            data=data, obs=frame, critic_obs=jnp.concatenate([frame, extras]), reward=reward,
            terminated=terminated.astype(reward.dtype), truncated=jnp.zeros(()),
            info=new_info, metrics=metrics)

    # ------------------------------------------------------------------ curricula
    def update_shared(self, state: State) -> State:
        """Reward and command curricula from batch statistics (leaves ``[B, ...]``)."""
        if not self._curriculum:
            return state
        cfg = self.config
        sh = state.info["shared"]
        done = ((state.terminated > 0) | (state.truncated > 0)).astype(jnp.float32)
        step = sh["step"][0]
        cl = rw.update_reward_curriculum(
            sh["cl"][0], step, done, state.info["episode_return"], cl_step=cfg.cl_step)
        n = jnp.sum(done)
        lin = jnp.sum(done * state.info["final_track_lin"]) / jnp.maximum(n, 1.0)
        good = lin / cfg.episode_length > 0.8 * REWARD_SCALES["tracking_lin_vel"] * self.dt
        widen = (step % cfg.episode_length == 0) & (n > 0) & good
        lim = cfg.max_curriculum
        grow = jnp.array([-0.2, 0.2, -0.2, 0.2]) * jnp.array([1, 1, cfg.widen_vy, cfg.widen_vy])
        rng = sh["cmd_range"][0]
        rng = jnp.where(widen, jnp.clip(rng + grow, -lim, lim), rng)
        b = done.shape[0]
        new_sh = {**sh, "cl": jnp.broadcast_to(cl, (b,)),
                  "cmd_range": jnp.broadcast_to(rng, (b, 4))}
        return state.replace(info={**state.info, "shared": new_sh})

    # ------------------------------------------------------------------ mirror
    def mirror_state(self, state: State) -> State:
        """The mirror image (y → −y) of an unbatched state, pure or wrapped.

        Physics: qpos, qvel, qacc_warmstart mirrored; other ``data`` fields are derived
        and recomputed by the next ``mjx.step`` (nothing in `step` reads them before).
        Observations are mirrored with the representation of their size (one frame or
        the stacked history, plus extras), so it applies to `VecEnv` per-env states
        (``jax.vmap(env.mirror_state)``). Task info is mirrored entry by entry.
        """
        J, L3, L1 = sto.STATIC_REP["joint"], sto.STATIC_REP["joint_perm"], sto.STATIC_REP["leg"]
        ids, d, info = self.ids, state.data, state.info
        root_p, root_v = SignedPerm([0, 1, 2, 3, 4, 5, 6], [1, -1, 1, 1, -1, 1, -1]), \
            SignedPerm([0, 1, 2, 3, 4, 5], [1, -1, 1, -1, 1, -1])

        def mir(x, root, adr):
            return x.at[:root.size].set(root(x[:root.size])).at[adr].set(J(x[adr]))

        data = d.replace(qpos=mir(d.qpos, root_p, ids.qadr), qvel=mir(d.qvel, root_v, ids.dadr),
                         qacc_warmstart=mir(d.qacc_warmstart, root_v, ids.dadr))
        ypos = SignedPerm([0, 1, 2], [1, -1, 1])
        cmd = {**info["cmd"], "heading": -info["cmd"]["heading"], "vy": -info["cmd"]["vy"],
               "u": info["cmd"]["u"].at[1].set(1.0 - info["cmd"]["u"][1])}
        dr = {**info["dr"], "damping": L3(info["dr"]["damping"]),
              "frictionloss": L3(info["dr"]["frictionloss"]), "com": ypos(info["dr"]["com"])}
        new = {
            **info, "cmd": cmd, "dr": dr, "clock": jnp.mod(info["clock"] + 0.5, 1.0),
            "motor": {k: L3(v) for k, v in info["motor"].items()},
            "last_action": J(info["last_action"]), "last_qvel": J(info["last_qvel"]),
            "delay": {"buf": J(info["delay"]["buf"]), "lag": L3(info["delay"]["lag"])},
            "feet_z": L1(info["feet_z"]), "feet_init": ypos(L1(info["feet_init"].T).T),
            "contacts": EXTRAS_SPEC.term("contacts").rep(info["contacts"]),
        }
        for k in ("final_obs", "final_critic_obs"):
            if k in info:
                new[k] = self._mirror_obs(info[k])
        return state.replace(data=data, obs=self._mirror_obs(state.obs),
                             critic_obs=self._mirror_obs(state.critic_obs), info=new)

    def _mirror_obs(self, x: jax.Array) -> jax.Array:
        return sto.mirror_obs(x)

DATA_INPUTS = ("time", "qpos", "qvel", "act", "history", "qacc_warmstart", "plugin_state",
               "ctrl", "qfrc_applied", "xfrc_applied", "eq_active", "mocap_pos", "mocap_quat",
               "userdata")
"""``mjx.Data`` fields that ``mjx.step`` reads (state, controls, inputs); the rest it
recomputes from these before use."""

_EVAL_KEYS = ("eval/heading_error", "eval/pos_power", "eval/speed_xy", "eval/upright",
              "eval/rear_height")
_TERM_KEYS = ("term/contact", "term/joint_limit", "term/stand_air", "term/abrupt")
"""Per-step flags of each termination cause (several may hold at once)."""


def make_env(config: StandTurnConfig, *, randomize: bool = True) -> StandTurn:
    """Registry factory: ``symmrl.envs.make("stand_turn", ...)``."""
    return StandTurn(config, randomize=randomize)
