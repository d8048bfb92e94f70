"""The slope task: CyberDog2 stands up on its rear legs and walks forward, up inclines of
up to 11.3° (SymmLoco's ``cyber2_walk_slope``). Registered as ``"slope"``.

The reference runs stand_turn's code on a terrain ("same code and observation"), so
`Slope` is `symmrl.envs.stand_turn.StandTurn` (observation, rewards, terminations,
reward and command curricula) with the slope's differences:

* the terrain (`symmrl.envs.slope_terrain`): each env walks on its own tile in
  tile-local coordinates, spawning at (1.5, U(±2)) at base z 0.18; the tile's incline
  is written into the env's model (`model`), and rewards, terminations and the delay's
  swing test read the terrain height as the reference does (`terrain_height`);
* commands vx ~ U(0.15, 0.3) rounded to 0.1 ({0.2, 0.3}), heading = current + U(±0.1π);
  upright vector (0.4, 0, 1); tracking scales 1.2, 0.5; terrain friction 0.4
  (`symmrl.envs.slope_config`);
* the level curriculum, per env at each reset (`carry_over`): up when the robot got
  more than 1.5 m from its spawn, down when it got less than |cmd|·T/2 (10·|cmd| m)
  in an episode longer than 100 steps, and a level past the top is replaced by a random
  one; initial level U{0, 1, 2}. Each env keeps its column (U{0..19} at creation:
  columns 0–9 sloped, 10–19 flat);
* per-step metrics of the level distribution (``terrain/level``, ``terrain/level_<k>``)
  and of the eval protocol (`symmrl.envs.slope_eval`).

The mirror (y → −y about the tile's centre line, y = 0 here) is `LeggedEnv`'s: the
terrain depends on x only, and the task's info entries declare their mirrors.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs import legged as lg
from symmrl.envs import slope_terrain as terrain
from symmrl.envs.base import State, with_params
from symmrl.envs.info_spec import InfoSpec, InfoTerm
from symmrl.envs.registry import TaskSpec
from symmrl.envs.slope_config import SlopeConfig, SlopeRewards
from symmrl.envs.slope_eval import METRICS, PROTOCOL
from symmrl.envs.stand_turn import StandTurn
from symmrl.symmetry import SignedPerm

__all__ = ["TASK", "Slope", "SlopeConfig", "SlopeRewards", "make_env"]

SLOPE_INFO = InfoSpec((
    InfoTerm("terrain", InfoSpec((
        InfoTerm("level", None, "int32 the tile's level (row), 0..5"),
        InfoTerm("column", None, "int32 the tile's column, 0..19 (kept for good)"),
        InfoTerm("u", None, "U(0, 1) draw of this episode's level (initial or random)"),
    )), "the env's tile; the mirror keeps it (the tile is symmetric about y = 0)"),
    InfoTerm("spawn", SignedPerm([0, 1], [1, -1]), "[2] base xy at the episode start"),
))
"""The slope's info entries beyond stand_turn's."""
LEVEL_KEYS = ("terrain/level",) + tuple(f"terrain/level_{k}" for k in range(terrain.NUM_LEVELS))
"""Per-step level metrics: the env's level, and one-hot per level (their batch means are
the level distribution)."""
EVAL_KEYS = METRICS
"""Per-step eval metrics (`symmrl.envs.slope_eval`)."""
DEMOTE_FRACTION = 0.5
"""Demote below this fraction of the distance the command asks for in a full episode."""


class Slope(StandTurn):
    """Stand up on the rear legs and walk up the slope at the commanded speed (pure,
    unbatched)."""

    scene = "slope"
    task_uniforms = 3
    flat_terrain = False
    extra_metrics = LEVEL_KEYS + EVAL_KEYS
    reference_test_mode = True

    def __init__(self, config: SlopeConfig = SlopeConfig(), *, randomize: bool = True):
        super().__init__(config, randomize=randomize)
        self.info_spec = self.info_spec + SLOPE_INFO
        self._resample = True  # the reference resamples in its test mode too (vx fixed)
        self._terrain_curriculum = config.terrain_curriculum and not self._test
        self._incline = np.zeros(self.mj_model.ngeom, bool)
        self._incline[self.mj_model.geom("incline").id] = True

    @property
    def test_mode(self) -> bool:
        """Evaluation settings (``eval_level`` set)."""
        return self.config.eval_level is not None

    # ------------------------------------------------------------------ terrain
    def model(self, info: dict):
        """This env's model: DR and the incline of its tile (`slope_terrain.incline_pose`)."""
        m = super().model(info)
        t = info["terrain"]
        pos, quat = terrain.incline_pose(terrain.slope(t["level"], t["column"]))
        mask = self._incline[:, None]
        return with_params(m, {"geom_pos": jnp.where(mask, pos, m.geom_pos),
                               "geom_quat": jnp.where(mask, quat, m.geom_quat)})

    def terrain_height(self, info: dict, xy: jax.Array) -> jax.Array:
        """``[...]`` the terrain height under ``xy [..., 2]`` as the reference's
        ``_get_heights_at_points`` reads it (`slope_terrain.sampled_height`)."""
        t = info["terrain"]
        return terrain.sampled_height(xy[..., 0], terrain.level_units(t["level"], t["column"]))

    # ------------------------------------------------------------------ commands
    def _initial_cmd_range(self) -> jax.Array:
        lo, hi = self.config.vx_range
        return jnp.array([lo, hi, 0.0, 0.0])

    def _sample_cmd(self, u, h, cmd_range):
        """From ``u[3]`` ~ U(0, 1): heading = h + U(±heading_range) (h in test mode);
        vx, vy from ``u[1:]`` (`_vel_from_u`)."""
        r = 0.0 if self._test else self.config.heading_range
        uv = u[1:3]
        return {"heading": lg.wrap_angle(h + r * (2.0 * u[0] - 1.0)), "u": uv,
                **self._vel_from_u(uv, cmd_range)}

    def _vel_from_u(self, u, cmd_range):
        if self._test:
            return {"vx": jnp.full((), self.config.eval_vx, u.dtype), "vy": jnp.zeros((), u.dtype)}
        return super()._vel_from_u(u, cmd_range)

    # ------------------------------------------------------------------ reset
    def _reset_task(self, data, u: jax.Array):
        """The spawn (1.5, U(±spawn_y_range)) and the tile: level U{0..init_level_max}
        (eval_level in test mode), column U{0..19}."""
        cfg = self.config
        y = 0.0 if self._test else cfg.spawn_y_range * (2.0 * u[0] - 1.0)
        qpos = data.qpos.at[0].set(terrain.SPAWN_X).at[1].set(y)
        if self._test:
            level = jnp.full((), cfg.eval_level, jnp.int32)
        else:
            level = jnp.floor(u[1] * (cfg.init_level_max + 1)).astype(jnp.int32)
        column = jnp.minimum(jnp.floor(u[2] * terrain.NUM_COLUMNS),
                             terrain.NUM_COLUMNS - 1).astype(jnp.int32)
        return data.replace(qpos=qpos), {
            "terrain": {"level": level, "column": column, "u": u[1]}, "spawn": qpos[:2]}

    def carry_over(self, old: State, new: State) -> State:
        """Also keeps the env's column and moves its level by the curriculum, from the
        finished episode (`next_level`)."""
        new = super().carry_over(old, new)
        fresh = new.info["terrain"]
        ter = {**fresh, "column": old.info["terrain"]["column"],
               "level": self.next_level(old, fresh["u"])}
        return new.replace(info={**new.info, "terrain": ter})

    def next_level(self, old: State, u: jax.Array) -> jax.Array:
        """The level after the episode of ``old`` (a finished, unbatched state): +1 if
        the base ended more than promote_distance from its spawn, −1 if less than
        |cmd|·T·0.5 after more than demote_steps steps (T = episode_length·dt), at least
        0; past the top: U{0..5} from ``u``. Unchanged without the terrain curriculum."""
        cfg, info = self.config, old.info
        level = info["terrain"]["level"]
        if self._terrain_curriculum:
            dist = jnp.linalg.norm(old.data.qpos[:2] - info["spawn"])
            speed = jnp.hypot(info["cmd"]["vx"], info["cmd"]["vy"])
            need = speed * cfg.episode_length * self.dt * DEMOTE_FRACTION
            up = dist > cfg.promote_distance
            down = (dist < need) & ~up & (info["t"] > cfg.demote_steps)
            level = level + up.astype(jnp.int32) - down.astype(jnp.int32)
        rand = jnp.minimum(jnp.floor(u * terrain.NUM_LEVELS), terrain.NUM_LEVELS - 1)
        return jnp.where(level >= terrain.NUM_LEVELS, rand.astype(jnp.int32),
                         jnp.maximum(level, 0))

    # ------------------------------------------------------------------ step
    def step(self, state: State, action: jax.Array) -> State:
        """stand_turn's step on the terrain, plus the level and eval metrics."""
        new = super().step(state, action)
        d0, d = state.data, new.data
        quat, qd = d.qpos[3:7], d.qvel[self.ids.dadr]
        v = lg.quat_rotate_inv(lg.yaw_quat(quat), d.qvel[0:3])
        power = d.actuator_force * qd  # the last substep's torque, as the reference
        level = state.info["terrain"]["level"]
        dtype = new.reward.dtype
        metrics = {
            "terrain/level": level.astype(dtype),
            **{f"terrain/level_{k}": (level == k).astype(dtype)
               for k in range(terrain.NUM_LEVELS)},
            "eval/dx": d.qpos[0] - d0.qpos[0], "eval/speed": v[0],
            "eval/vel_error": jnp.abs(v[0] - new.info["cmd"]["vx"]),
            "eval/power": jnp.sum(power), "eval/power_pos": jnp.sum(jax.nn.relu(power)),
        }
        return new.replace(metrics={**new.metrics, **metrics})


def make_env(config: SlopeConfig, *, randomize: bool = True) -> Slope:
    """Registry factory: ``symmrl.envs.make("slope", ...)``."""
    return Slope(config, randomize=randomize)


TASK = TaskSpec(make_env, SlopeConfig, PROTOCOL)
"""The registry's entry (`symmrl.envs.registry`): factory, config, eval protocol."""
