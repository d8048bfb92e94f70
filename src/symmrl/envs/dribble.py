"""The dribble task: Go1 dribbles a soccer ball at a commanded world-frame ball velocity
(SymmLoco branch ``dribbling``, a DribbleBot fork). Registered as ``"dribble"``.

This module holds the task only: the ball (drag, per-step jumps and velocity resets, the
stale observed position), the ground tiles' friction and restitution, commands, the gait
clock, rewards (combined "ji22 style", `ji22`), terminations and its info entries. Its
config is `symmrl.envs.dribble_config`, its observation terms `symmrl.envs.dribble_obs`,
the ball's bounce (restitution → contact solref) `symmrl.envs.dribble_bounce`; the robot
is the value `GO1`; physics, DR (payload, motor strength and offsets), the delayed PD,
contacts, `carry_over` of the physics and the mirror (the ball's free joint included)
are `symmrl.envs.legged.LeggedEnv`'s.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs import dribble_bounce as bounce
from symmrl.envs import dribble_obs as dro
from symmrl.envs import legged as lg
from symmrl.envs import rewards as rw
from symmrl.envs.base import State, with_params
from symmrl.envs.dribble_config import DribbleConfig, DribbleRewards
from symmrl.envs.dribble_eval import PROTOCOL
from symmrl.envs.dribble_obs import EXTRAS_SPEC, FRAME_SPEC
from symmrl.envs.info_spec import InfoSpec, InfoTerm, PhaseShift
from symmrl.envs.registry import TaskSpec
from symmrl.envs.robots.go1 import GO1, ROBOT_FRICTION, THIGH_NAMES
from symmrl.symmetry import MDPSymmetry, SignedPerm, negated, polar_vector

__all__ = ["EXTRAS_SPEC", "FRAME_SPEC", "NONPOSITIVE_TERMS", "TASK", "Dribble",
           "DribbleConfig", "DribbleRewards", "ball_drag", "ji22", "make_env", "tile_index",
           "tile_mirror"]

BALL_BODY = "ball"
BALL_PAIR = "ball_floor"
"""The scene's ball-floor contact pair: its friction and solref are the tile's under the
ball (the floor geom's, the tile's under the trunk, make every other floor contact)."""
BALL_FRICTION = ROBOT_FRICTION
"""The ball's own friction: the reference gives it the robot asset's default material."""
BALL_MASS = 0.318
"""The reference's nominal ball mass, kg (scaled per env by ``ball_mass_factor``)."""
PENALIZED = THIGH_NAMES + tuple(n.replace("thigh", "calf") for n in THIGH_NAMES)
"""Bodies of the collision term (the reference's ``penalize_contacts_on``: thigh, calf)."""
SHOULDERS = THIGH_NAMES[:2]
"""FL, FR thigh origins: the ball rewards' "shoulder" points. The reference reads
``FR_thigh_shoulder`` and ``FL_thigh_shoulder``, and the latter is collapsed into another
body there (only FR's link is kept), which makes its rewards asymmetric; these two points
mirror into each other (docs/deviations.md, "Go1 / dribble")."""
NONPOSITIVE_TERMS = ("tracking_contacts_shaped_force", "tracking_contacts_shaped_vel")
"""Terms whose raw values are ≤ 0; every other term's are ≥ 0 (see `ji22`)."""

TASK_INFO = InfoSpec((
    InfoTerm("key", None, "the step's PRNG key"),
    InfoTerm("t", None, "policy steps in this episode"),
    InfoTerm("shared", None, "replicated over the batch: step (the global step count)"),
    InfoTerm("cmd", InfoSpec((
        InfoTerm("vx", None, "commanded world-frame ball vx, m/s"),
        InfoTerm("vy", negated(1), "commanded world-frame ball vy, m/s"),
        InfoTerm("body_height", None, "body-height command"),
        InfoTerm("stance_width", None, "stance-width command"),
        InfoTerm("stance_length", None, "stance-length command"),
        InfoTerm("aux", None, "aux command"),
    )), "the command"),
    InfoTerm("gait", PhaseShift(0.5), "gait index in [0, 1)"),
    InfoTerm("ball_obs", polar_vector(), "[3] the observed (possibly stale) ball position"),
    InfoTerm("ball", InfoSpec((
        InfoTerm("mass", None, "ball mass factor (per env, at creation)"),
        InfoTerm("drag", None, "ball drag coefficient d (redrawn every drag_resample_steps)"),
    )), "the ball's parameters (kept across resets)"),
    InfoTerm("ground_friction", None, "the friction of the tile under the trunk"),
    InfoTerm("ball_tile", InfoSpec((
        InfoTerm("friction", None, "friction of the tile under the ball"),
        InfoTerm("restitution", None, "restitution of the tile under the ball"),
    )), "the tile under the ball (its contact's friction and bounce)"),
    InfoTerm("action", GO1.joint_rep, "[12] a_t"),
    InfoTerm("prev_action", GO1.joint_rep, "[12] a_t−1"),
    InfoTerm("target", GO1.joint_rep, "[12] the applied joint targets (last substep)"),
    InfoTerm("prev_target", GO1.joint_rep, "[12] the previous step's"),
    InfoTerm("last_qvel", GO1.joint_rep, "[12] previous joint velocities"),
))
"""The task's info entries; `Dribble.info_spec` adds the machinery's (`legged_info`)."""


def ball_drag(v: jax.Array, d: jax.Array) -> jax.Array:
    """The reference's ball drag on x, y: ``−d·v²·sign(v)`` per axis; ``v [3]`` -> ``[2]``."""
    return -d * v[:2] ** 2 * jnp.sign(v[:2])


def ji22(terms: dict[str, jax.Array], nonpositive: tuple[str, ...], scales: dict[str, float],
         sigma: float) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``(r, P, N)``: r = P·exp(N/σ) of scaled reward terms ("ji22 style").

    A term goes into P if its scaled values are ≥ 0 (scale and raw value of one sign),
    else into N. The reference decides by the sign of each term's sum over the batch;
    the raw values of every term have a fixed sign (``nonpositive`` are ≤ 0, the rest ≥
    0), so this static split is the same except where a sum is 0, which adds 0 either way,
    or NaN: the reference then adds the term to neither (``dribbling_robot_ball_yaw``,
    whose default scale is therefore 0, `DribbleRewards`).
    """
    pos = [v for k, v in terms.items() if (scales[k] >= 0) != (k in nonpositive)]
    neg = [v for k, v in terms.items() if (scales[k] >= 0) == (k in nonpositive)]
    p = sum(pos, jnp.zeros(()))
    n = sum(neg, jnp.zeros(()))
    return p * jnp.exp(n / sigma), p, n


def border_mask(key: jax.Array, n: int, inner: int) -> jax.Array:
    """``[n * n]`` bool, True on the tiles of an ``n x n`` grid centred on the spawn tile
    that lie outside the reference's inner ``inner x inner`` square (its border rings, or
    beyond its terrain), for a spawn tile drawn uniformly on that square. The draw
    mirrors into itself: spawn column k ↦ inner − 1 − k."""
    k = jax.random.randint(key, (2,), 0, inner)
    d = jnp.arange(n) - n // 2
    inside = (k[:, None] + d >= 0) & (k[:, None] + d < inner)  # [2, n]: x, y
    return ~(inside[0][:, None] & inside[1][None, :]).reshape(-1)


def tile_mirror(n: int) -> SignedPerm:
    """The mirror of an ``n x n`` tile grid flattened ``[ix * n + iy]``: iy → n − 1 − iy."""
    ix, iy = np.divmod(np.arange(n * n), n)
    return SignedPerm(tuple(int(i) for i in ix * n + (n - 1 - iy)), (1,) * (n * n))


def tile_index(xy: jax.Array, n: int, size: float) -> jax.Array:
    """The flat index of the tile under ``xy [2]`` in the ``n x n`` grid of ``size`` m
    tiles centred on the origin (the edge tiles extend beyond it)."""
    i = jnp.clip(jnp.floor(xy / size + n / 2).astype(jnp.int32), 0, n - 1)
    return i[0] * n + i[1]


def _unit(v: jax.Array) -> jax.Array:
    """``v / |v|``, 0 for a zero vector (the reference divides by zero: NaN)."""
    n = jnp.linalg.norm(v)
    return jnp.where(n > 0, v / jnp.where(n > 0, n, 1.0), 0.0)


def _euler_yaw(q: jax.Array) -> jax.Array:
    """The Z-Y-X Euler yaw of a wxyz quaternion (the reference's ``get_euler_xyz``)."""
    w, x, y, z = q
    return jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class Dribble(lg.LeggedEnv):
    """Dribble a ball at the commanded velocity (pure, unbatched)."""

    obs_spec = FRAME_SPEC
    critic_extras_spec = EXTRAS_SPEC
    obs_noise = dro.NOISE_SCALE
    persistent_info = ("dr", "shared", "ball")
    action_limit = 10.0
    """The reference's ``train_dribbling.py`` sets ``clip_actions = 10``."""

    def __init__(self, config: DribbleConfig = DribbleConfig(), *, randomize: bool = True):
        super().__init__(GO1, "ball", config, randomize=randomize)
        n = config.ground_tiles
        self.info_spec = self.legged_info + TASK_INFO + InfoSpec((
            InfoTerm("tiles", tile_mirror(n), f"[{n * n}] the tile frictions, [ix * {n} + iy]"),
            InfoTerm("tile_restitution", tile_mirror(n), f"[{n * n}] the tile restitutions"),
        ))
        mj = self.mj_model
        self.ball_body = mj.body(BALL_BODY).id
        self.ball_pair = mj.pair(BALL_PAIR).id
        self.bounce = bounce.BounceContact.of(mj, self.ball_pair, self.ball_body)
        jnt = mj.body_jntadr[self.ball_body]
        self.ball_qpos, self.ball_dof = int(mj.jnt_qposadr[jnt]), int(mj.jnt_dofadr[jnt])
        self._ball_inertia = np.array(mj.body_inertia[self.ball_body])
        self._penalized = self.tracked_index(PENALIZED)
        self._feet = self.tracked_index(GO1.foot_bodies)
        self._shoulders = np.array([mj.body(n).id for n in SHOULDERS])
        self._soft = rw.soft_limits(np.asarray(GO1.joint_lower), np.asarray(GO1.joint_upper),
                                    config.soft_dof_pos_limit)
        # per-step uniforms: ball jump (1 + 3), velocity reset (1 + 3), vision, command
        self._n_step_u = 8 + 1 + 6 + lg.motor_uniforms(config.dr, GO1.num_joints) + 1

    @property
    def symmetry(self) -> MDPSymmetry:
        """Frame, frame ⊕ extras, joints; the adaptation module's output stands for the
        extras (base velocity in the body frame, ball velocity in the world frame), as the
        reference's ``[rep_O3, rep_O3]``."""
        frame = FRAME_SPEC.rep
        return MDPSymmetry(frame, frame.concat(EXTRAS_SPEC.rep), GO1.joint_rep,
                           EXTRAS_SPEC.rep)

    # ------------------------------------------------------------------ model
    def model(self, info: dict):
        """The layer's DR model, with this env's ball mass and ground friction, and the
        ball-floor contact of the tile under the ball (its friction; with
        ``restitution``, the solref of its bounce, `ball_solref`)."""
        m = super().model(info)
        f = info["ball"]["mass"]
        floor = np.zeros(m.geom_friction.shape, bool)
        floor[self.ids.floor, 0] = True
        mu_ball = self.ball_friction(info)
        params = {
            "body_mass": m.body_mass.at[self.ball_body].set(BALL_MASS * f),
            "body_inertia": m.body_inertia.at[self.ball_body].set(
                jnp.asarray(self._ball_inertia) * f),
            "geom_friction": jnp.where(floor, lg.physx_friction(ROBOT_FRICTION,
                                                                info["ground_friction"]),
                                       m.geom_friction),
            "pair_friction": m.pair_friction.at[self.ball_pair, 0:2].set(mu_ball),
        }
        if self.config.restitution:
            params["pair_solref"] = m.pair_solref.at[self.ball_pair].set(
                self.ball_solref(info, mu_ball))
        return with_params(m, params)

    def ball_friction(self, info: dict) -> jax.Array:
        """The ball-floor contact's friction: PhysX's average of the ball's and the tile's
        under the ball."""
        return lg.physx_friction(BALL_FRICTION, info["ball_tile"]["friction"])

    def ball_restitution(self, info: dict) -> jax.Array:
        """The ball-floor contact's coefficient of restitution: PhysX's average of the
        ball's (``ball_restitution``) and the tile's under the ball."""
        return bounce.physx_restitution(self.config.ball_restitution,
                                        info["ball_tile"]["restitution"])

    def ball_solref(self, info: dict, mu: jax.Array | None = None) -> jax.Array:
        """``[2]`` the ball-floor pair's solref for `ball_restitution` (the env's ball
        mass and the contact friction ``mu``, default `ball_friction`;
        `symmrl.envs.dribble_bounce.bounce_solref`)."""
        mu = self.ball_friction(info) if mu is None else mu
        return bounce.bounce_solref(self.ball_restitution(info),
                                    BALL_MASS * info["ball"]["mass"], mu, self.bounce)

    def _ball_tile(self, info: dict, ball: jax.Array) -> dict[str, jax.Array]:
        """The friction and restitution of the tile under ``ball [3]``."""
        i = tile_index(ball[:2], self.config.ground_tiles, self.config.tile_size)
        return {"friction": info["tiles"][i], "restitution": info["tile_restitution"][i]}

    # ------------------------------------------------------------------ commands
    def _sample_cmd(self, u: jax.Array) -> dict[str, jax.Array]:
        """From ``u[6]`` ~ U(0, 1): vx, vy ~ U(±vel_range), both zeroed below min_vel (vy's
        sign set by ``cmd_vy_sign``; ``eval_cmd``: fixed); the observed-only gait commands."""
        cfg = self.config
        v = cfg.vel_range * (2.0 * u[:2] - 1.0)
        if cfg.cmd_vy_sign:
            v = v.at[1].set(cfg.cmd_vy_sign * jnp.abs(v[1]))
        v = v * (jnp.linalg.norm(v) > cfg.min_vel)
        if cfg.eval_cmd is not None:
            v = jnp.asarray(cfg.eval_cmd, v.dtype)
        lerp = lambda r, x: r[0] + (r[1] - r[0]) * x
        return {"vx": v[0], "vy": v[1], "body_height": cfg.body_height_range * (2 * u[2] - 1),
                "stance_width": lerp(cfg.stance_width_range, u[3]),
                "stance_length": lerp(cfg.stance_length_range, u[4]),
                "aux": lerp(cfg.aux_range, u[5])}

    # ------------------------------------------------------------------ observation
    def observe(self, data, info) -> tuple[jax.Array, jax.Array]:
        """Noise-free (frame [78], extras [6]) from qpos/qvel and info (no forward)."""
        return dro.observe(self, data, info)

    # ------------------------------------------------------------------ reset
    def reset(self, key: jax.Array) -> State:
        """A fresh episode (cheap, no `mjx.forward`): q = q0·U(0.5, 1.5), q̇ = 0, base at
        U(±0.2) with yaw U(±π) and velocities U(±0.5); ball at U(±1, ±1, 0.5 ± 0.2) moving
        at U(±0.5, ±0.5, ±0.3); the tiles' friction and restitution."""
        k_info, k_dr, k_u = jax.random.split(key, 3)
        cfg, nj = self.config, GO1.num_joints
        n_tiles = cfg.ground_tiles ** 2
        n_task = nj + 3 + 6 + 3 + 3 + 6 + 2 + n_tiles + FRAME_SPEC.size
        u = jax.random.uniform(k_u, (self.reset_uniforms + n_task,))
        data, legged, rest = self.reset_state(k_dr, u, GO1.default_pose, cfg.base_z)
        u_q, u_base, u_vel, u_bp, u_bv, u_cmd, u_ball, u_noise = jnp.split(
            rest, np.cumsum([nj, 3, 6, 3, 3, 6, 2 + n_tiles]))
        lo, hi = cfg.joint_scale_range
        q = jnp.asarray(GO1.default_pose) * (lo + (hi - lo) * u_q)
        yaw = cfg.yaw_range * (2 * u_base[2] - 1)
        base = jnp.concatenate([cfg.xy_range * (2 * u_base[:2] - 1), jnp.array([cfg.base_z]),
                                jnp.stack([jnp.cos(yaw / 2), 0 * yaw, 0 * yaw,
                                           jnp.sin(yaw / 2)])])
        ball = jnp.array([0.0, 0.0, cfg.ball_height]) + jnp.asarray(cfg.ball_pos_range) * (
            2 * u_bp - 1)
        bq = self.ball_qpos
        qpos = (data.qpos.at[0:7].set(base).at[self.ids.qadr].set(q).at[bq:bq + 3].set(ball)
                .at[bq + 3:bq + 7].set(jnp.array([1.0, 0.0, 0.0, 0.0])))
        bd = self.ball_dof
        qvel = (jnp.zeros_like(data.qvel).at[0:6].set(cfg.root_vel_range * (2 * u_vel - 1))
                .at[bd:bd + 3].set(jnp.asarray(cfg.ball_vel_range) * (2 * u_bv - 1)))
        data = data.replace(qpos=qpos, qvel=qvel)
        lerp = lambda r, x: (r[0] + (r[1] - r[0]) * x if self.randomize else
                             jnp.asarray(0.5 * (r[0] + r[1]), lg.default_float()))
        q0 = jnp.asarray(GO1.default_pose)
        tiles = jnp.broadcast_to(lerp(cfg.ground_friction, u_ball[2:]), (n_tiles,))
        if self.randomize and cfg.border:  # the reference's border, from a key of its own
            border = border_mask(jax.random.fold_in(k_u, 2), cfg.ground_tiles, cfg.spawn_tiles)
            tiles = jnp.where(border, jnp.asarray(cfg.border_friction, tiles.dtype), tiles)
        # from a key of their own: the draws above are those of before restitution
        u_rest = jax.random.uniform(jax.random.fold_in(k_u, 1), (n_tiles,))
        ground = {"tiles": tiles, "tile_restitution": jnp.broadcast_to(
            lerp(cfg.ground_restitution, u_rest), (n_tiles,))}
        info = self.info_spec.build({
            **legged, "key": k_info, "t": jnp.zeros((), jnp.int32),
            "shared": {"step": jnp.zeros((), jnp.int32)}, "cmd": self._sample_cmd(u_cmd),
            "gait": jnp.asarray(cfg.init_clock, lg.default_float()),
            "ball_obs": dro.ball_local(base[3:7], base[0:3], ball),
            "ball": {"mass": lerp(cfg.ball_mass_factor, u_ball[0]),
                     "drag": lerp(cfg.ball_drag_range, u_ball[1])},
            "ground_friction": tiles[n_tiles // 2], **ground,  # spawn: the middle tile
            "ball_tile": self._ball_tile(ground, ball),
            "action": jnp.zeros(nj), "prev_action": jnp.zeros(nj), "target": q0,
            "prev_target": q0, "last_qvel": jnp.zeros(nj),
        })
        return self.first_state(data, info, u_noise, _METRICS)

    def carry_over(self, old: State, new: State) -> State:
        """Keeps DR, the global step and the ball's parameters (`persistent_info`); with
        ``history_reset=False`` the reference's quirk: the stacked history goes on across
        the reset (works on wrapped states: frames oldest first)."""
        new = super().carry_over(old, new)
        f = FRAME_SPEC.size
        if self.config.history_reset or new.obs.shape[-1] == f:
            return new
        obs = jnp.concatenate([old.obs[f:], new.obs[-f:]])
        extras = new.critic_obs[new.obs.shape[-1]:]
        return new.replace(obs=obs, critic_obs=jnp.concatenate([obs, extras]))

    # ------------------------------------------------------------------ step
    def _ball_dr(self, data, u: jax.Array):
        """Per-step ball randomization from ``u[8]``: a jump, a velocity reset."""
        cfg, bq, bd = self.config, self.ball_qpos, self.ball_dof
        if not self.randomize:
            return data
        jump = (u[0] < cfg.ball_pos_reset_prob) * jnp.asarray(cfg.ball_pos_reset_range) * (
            2 * u[1:4] - 1)
        reset = u[4] < cfg.ball_vel_reset_prob
        v = jnp.where(reset, jnp.asarray(cfg.ball_vel_reset_range) * (2 * u[5:8] - 1),
                      data.qvel[bd:bd + 3])
        return data.replace(qpos=data.qpos.at[bq:bq + 3].add(jump),
                            qvel=data.qvel.at[bd:bd + 3].set(v))

    def step(self, state: State, action: jax.Array) -> State:
        cfg, info, nj = self.config, state.info, GO1.num_joints
        bd = self.ball_dof
        # the drag of the step's start velocity acts over all substeps (as the reference)
        f = ball_drag(state.data.qvel[bd:bd + 3], info["ball"]["drag"])
        xfrc = state.data.xfrc_applied.at[self.ball_body, 0:2].set(f)
        sim = self.simulate(state.replace(data=state.data.replace(xfrc_applied=xfrc)), action)
        key, k_u = jax.random.split(info["key"])
        n_motor = lg.motor_uniforms(cfg.dr, nj)
        u_ball, u_vis, u_cmd, u_motor, u_drag, u_noise = jnp.split(
            jax.random.uniform(k_u, (self._n_step_u + FRAME_SPEC.size,)),
            np.cumsum([8, 1, 6, n_motor, 1]))
        data = self._ball_dr(sim.data, u_ball)
        t = info["t"] + 1
        shared = {"step": info["shared"]["step"] + 1}
        if self._push:  # off in the reference (and by default): no extra draw then
            key, k_push = jax.random.split(key)
            data = self.push(data, jax.random.uniform(k_push, (2,)), shared["step"])
        quat, base = data.qpos[3:7], data.qpos[0:3]
        ball = data.qpos[self.ball_qpos:self.ball_qpos + 3]
        seen = dro.ball_local(quat, base, ball)
        ball_obs = jnp.where(u_vis[0] < cfg.ball_obs_prob, seen, info["ball_obs"])
        cmd = jax.tree.map(lambda n, o: jnp.where(t % cfg.resample_steps == 0, n, o),
                           self._sample_cmd(u_cmd), info["cmd"])
        motor = info["motor"]
        if self.randomize:
            new_motor = lg.motor_from_uniform(u_motor, cfg.dr, True, nj)
            motor = jax.tree.map(lambda n, o: jnp.where(t % cfg.motor_resample_steps == 0, n, o),
                                 new_motor, motor)
        lo, hi = cfg.ball_drag_range
        drag = jnp.where(self.randomize & (shared["step"] % cfg.drag_resample_steps == 0),
                         lo + (hi - lo) * u_drag[0], info["ball"]["drag"])
        k = self.kinematics(sim)
        nxt = {
            **info, **sim.info, "key": key, "t": t, "shared": shared, "cmd": cmd,
            "motor": motor, "gait": jnp.mod(info["gait"] + self.dt * cfg.gait_frequency, 1.0),
            "ball_obs": ball_obs, "ball": {**info["ball"], "drag": drag},
            "ground_friction": info["tiles"][tile_index(base[:2], cfg.ground_tiles,
                                                        cfg.tile_size)],
            "ball_tile": self._ball_tile(info, ball),
            "action": sim.action, "prev_action": info["action"],
            "target": GO1.joint_targets(sim.applied), "prev_target": info["target"],
            "last_qvel": k.qd,
        }
        terms = self._reward_terms(info, nxt, data, sim, k)
        scales = dataclasses.asdict(cfg.reward_scales)
        reward, pos, neg = ji22(terms, NONPOSITIVE_TERMS, scales, cfg.sigma_rew_neg)
        v_ball = data.qvel[bd:bd + 3]
        metrics = {f"reward/{name}": v for name, v in terms.items()}
        metrics.update({
            "ji22/pos": pos, "ji22/neg": neg,
            "eval/ball_vel_error": jnp.linalg.norm(jnp.stack([cmd["vx"], cmd["vy"]])
                                                   - v_ball[:2]),
            "eval/ball_distance": jnp.linalg.norm((ball - base)[:2]),
        })
        terminated = data.qpos[2] < cfg.terminal_height
        return self.next_state(state, data, nxt, u_noise, reward, terminated, metrics)

    def _shoulders_body_frame(self, data) -> tuple[jax.Array, jax.Array]:
        """``([2, 3], [2, 3])``: FL, FR thigh-origin positions (relative to the base) and
        velocities, both in the body frame (positions at the start of the last substep)."""
        tr, sh = self.ids.trunk, self._shoulders
        quat = data.xquat[tr]
        rel = data.xpos[sh] - data.xpos[tr]
        cvel = data.cvel[sh]
        v = cvel[:, 3:] - jnp.cross(data.xpos[sh] - data.subtree_com[tr], cvel[:, :3])
        rot = jax.vmap(lambda x: lg.quat_rotate_inv(quat, x))
        return rot(rel), rot(v)

    def _reward_terms(self, prev, nxt, data, sim: lg.Simulated,
                      k: lg.Kinematics) -> dict[str, jax.Array]:
        """Every reward term × scale × dt (SymmLoco ``soccer_rewards.py``)."""
        cfg, dt = self.config, self.dt
        quat = data.qpos[3:7]
        grav = lg.quat_rotate_inv(quat, jnp.array([0.0, 0.0, -1.0]))
        cmd = jnp.stack([nxt["cmd"]["vx"], nxt["cmd"]["vy"]])
        speed = jnp.linalg.norm(cmd)
        v_ball = data.qvel[self.ball_dof:self.ball_dof + 2]
        ball_obs = nxt["ball_obs"]
        sh_p, sh_v = self._shoulders_body_frame(data)
        to_ball = jax.vmap(_unit)(ball_obs[None, :2] - sh_p[:, :2])
        approach = speed - jnp.sum(to_ball * sh_v[:, :2], axis=-1)
        d_hat = _unit(data.qpos[self.ball_qpos:self.ball_qpos + 2] - data.qpos[0:2])
        c_hat = _unit(cmd)
        yaw = _euler_yaw(quat)
        heading = jnp.stack([jnp.cos(yaw), jnp.sin(yaw)])
        phases = dro.foot_phases(nxt["gait"], cfg)
        contact = dro.desired_contacts(phases, cfg.kappa_gait)
        f_feet = k.fnorm[self._feet]
        v_feet = jnp.linalg.norm(k.foot_v, axis=-1)
        first = (prev["action"] != 0).astype(grav.dtype)
        second = first * (prev["prev_action"] != 0)
        tgt, tgt1, tgt2 = nxt["target"], prev["target"], prev["prev_target"]
        angle = lg.wrap_angle(jnp.arctan2(cmd[1], cmd[0]) - jnp.arctan2(v_ball[1], v_ball[0]))
        raw = {
            "orientation": jnp.sum(grav[:2] ** 2),
            "torques": jnp.sum(sim.tau ** 2),
            "dof_vel": rw.r_dof_vel(k.qd),
            "dof_acc": rw.r_dof_acc(k.qd, prev["last_qvel"], dt),
            "collision": jnp.sum(k.fnorm[self._penalized] > 0.1).astype(grav.dtype),
            "action_rate": rw.r_action_rate(sim.action, prev["action"]),
            "tracking_contacts_shaped_force": -jnp.mean(
                (1 - contact) * (1 - jnp.exp(-f_feet ** 2 / cfg.gait_force_sigma))),
            "tracking_contacts_shaped_vel": -jnp.mean(
                contact * (1 - jnp.exp(-v_feet ** 2 / cfg.gait_vel_sigma))),
            "dof_pos_limits": rw.r_dof_pos_limits(k.q, *self._soft),
            "dof_pos": jnp.sum((k.q - jnp.asarray(GO1.default_pose)) ** 2),
            "action_smoothness_1": jnp.sum((tgt - tgt1) ** 2 * first),
            "action_smoothness_2": jnp.sum((tgt - 2 * tgt1 + tgt2) ** 2 * second),
            "dribbling_robot_ball_vel": jnp.max(jnp.exp(-jax.nn.relu(approach) ** 2)),
            "dribbling_robot_ball_pos": jnp.max(
                jnp.exp(-4.0 * jnp.sum((ball_obs[None] - sh_p) ** 2, axis=-1))),
            "dribbling_ball_vel": jnp.exp(-jnp.sum((cmd - v_ball) ** 2)
                                          / (2 * cfg.tracking_sigma)),
            "dribbling_robot_ball_yaw": jnp.exp(-2.0 * ((jnp.linalg.norm(c_hat) - d_hat @ c_hat)
                                                        + (1.0 - d_hat @ heading))),
            "dribbling_ball_vel_norm": jnp.exp(-2.0 * (speed - jnp.linalg.norm(v_ball)) ** 2),
            "dribbling_ball_vel_angle": 1.0 - angle ** 2 / jnp.pi ** 2,
        }
        return rw.scale_terms(raw, cfg.reward_scales, dt)


    # ------------------------------------------------------------------ viewer
    def command_arrows(self, info: dict) -> dict[str, jax.Array]:
        """World-frame vectors ``[3]`` that ``symmrl.view`` draws from the base: the
        commanded ball velocity (1 m per m/s)."""
        c = info["cmd"]
        return {"ball velocity": jnp.stack([c["vx"], c["vy"], jnp.zeros_like(c["vx"])])}

    def paths(self, qpos) -> dict[str, jax.Array]:
        """World xy ``[..., 2]`` from ``qpos [..., nq]`` that ``symmrl.view --plot`` draws
        in its top view beside the base's: the ball's."""
        return {"ball": qpos[..., self.ball_qpos:self.ball_qpos + 2]}

_METRICS = ("ji22/pos", "ji22/neg", "eval/ball_vel_error", "eval/ball_distance")


def make_env(config: DribbleConfig, *, randomize: bool = True) -> Dribble:
    """Registry factory: ``symmrl.envs.make("dribble", ...)``."""
    return Dribble(config, randomize=randomize)


TASK = TaskSpec(make_env, DribbleConfig, PROTOCOL)
"""The registry's entry (`symmrl.envs.registry`): factory, config, eval protocol
(`symmrl.envs.dribble_eval`)."""
