"""The stand_turn task: CyberDog2 stands up on its rear legs and turns to commanded
headings (SymmLoco's ``cyber2_stand_dance``). Registered as ``"stand_turn"``.

This module holds the task only: commands, rewards, terminations, curricula and its
info entries. Its config (reward scales included) is `symmrl.envs.stand_turn_config`,
its observation terms `symmrl.envs.stand_turn_obs`, its eval protocol
`symmrl.envs.stand_turn_eval`; the robot is the value `CYBERDOG2`; physics, DR, the
delayed PD, contacts, pushes, the obs noise, `carry_over` of the physics and the mirror
are `symmrl.envs.legged.LeggedEnv`'s; the terminations, reward terms and info entries
the three CyberDog2 tasks share are `symmrl.envs.legged.rear_stand`'s.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from symmrl.envs import legged as lg
from symmrl.envs import rewards as rw
from symmrl.envs import stand_turn_obs as sto
from symmrl.envs.base import State
from symmrl.envs.info_spec import InfoSpec, InfoTerm, PhaseShift, UnitFlip
from symmrl.envs.legged import rear_stand as rs
from symmrl.envs.registry import TaskSpec
from symmrl.envs.robots.cyberdog2 import CYBERDOG2
from symmrl.envs.stand_turn_config import StandTurnConfig, StandTurnRewards
from symmrl.envs.stand_turn_eval import PROTOCOL
from symmrl.envs.stand_turn_obs import (
    ALLOWED_INITIAL,
    CONTACT_BODIES,
    EXTRAS_SPEC,
    FRAME_SPEC,
    TERMINATE_BODIES,
)
from symmrl.symmetry import negated

__all__ = ["EXTRAS_SPEC", "FRAME_SPEC", "TASK", "StandTurn", "StandTurnConfig",
           "StandTurnRewards", "make_env"]


TASK_INFO = InfoSpec((
    InfoTerm("key", None, "the step's PRNG key"),
    InfoTerm("t", None, "policy steps in this episode"),
    InfoTerm("clock", PhaseShift(0.5), "gait phase in [0, 1)"),
    InfoTerm("shared", None, "curricula replicated over the batch: step, cl, cmd_range"),
    InfoTerm("cmd", InfoSpec((
        InfoTerm("heading", negated(1), "commanded heading, rad"),
        InfoTerm("u", UnitFlip((False, True)), "[2] the U(0, 1) draws of vx, vy"),
        InfoTerm("vx", None, "commanded vx, m/s"),
        InfoTerm("vy", negated(1), "commanded vy, m/s"),
    )), "the command"),
    *rs.info_terms(CYBERDOG2, EXTRAS_SPEC.term("contacts")),
    InfoTerm("ep_track_lin", None, "this episode's Σ tracking_lin_vel reward"),
    InfoTerm("final_track_lin", None, "the last finished episode's (command curriculum)"),
))
"""The task's info entries; `StandTurn.info_spec` adds the machinery's (`legged_info`)."""
_EVAL_KEYS = ("eval/heading_error", "eval/pos_power", "eval/speed_xy", "eval/upright",
              "eval/rear_height")
_CAUSES = ("contact", "joint_limit", "stand_air", "abrupt")
"""The termination causes (`RearStand.terminations`), in order."""
_TERM_KEYS = tuple(f"term/{c}" for c in _CAUSES)
"""Per-step flags of each termination cause (several may hold at once)."""


HEADING_ARROW = 0.5
"""m: the length of the heading arrow `symmrl.view` draws (`StandTurn.command_arrows`)."""


class StandTurn(lg.LeggedEnv):
    """Stand up on the rear legs and turn to the commanded heading (pure, unbatched)."""

    obs_spec = FRAME_SPEC
    critic_extras_spec = EXTRAS_SPEC
    obs_noise = sto.NOISE_SCALE
    scene = "flat"
    """The robot's scene (``scene_<name>.xml``)."""
    task_uniforms = 0
    """Extra U(0, 1) draws of `reset` for `_reset_task` (a subclass's; none here)."""
    reference_test_mode = False
    """Whether the test mode follows the reference's ``test.py`` (obs noise and DR on, the
    trunk COM offset 0), as slope's does; stand_turn's own protocol (the reference has
    no test code for it) turns the obs noise off instead."""

    def __init__(self, config: StandTurnConfig = StandTurnConfig(), *, randomize: bool = True):
        super().__init__(CYBERDOG2, self.scene, config, randomize=randomize)
        self.info_spec = self.legged_info + TASK_INFO
        self.stand = rs.RearStand(self, CONTACT_BODIES, TERMINATE_BODIES, ALLOWED_INITIAL)
        self._test = self.test_mode
        self._resample = not self._test  # commands resampled every resample_steps
        self._noise = randomize and (self.reference_test_mode or not self._test)
        self._push = self._push and not self._test
        self._curriculum = config.curriculum and not self._test
        self._zero_com = self._test and self.reference_test_mode

    @property
    def test_mode(self) -> bool:
        """Evaluation commands, no curricula, pushes or obs noise (``eval_turn`` set)."""
        return self.config.eval_turn is not None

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

    def command_arrows(self, info: dict) -> dict[str, jax.Array]:
        """World-frame vectors ``[3]`` that ``symmrl.view`` draws from the base: the
        commanded heading, `HEADING_ARROW` m long (a mirror twin's is its mirror image)."""
        h = info["cmd"]["heading"]
        return {"heading": HEADING_ARROW * jnp.stack([jnp.cos(h), jnp.sin(h), jnp.zeros_like(h)])}

    # ------------------------------------------------------------------ observation
    def observe(self, data, info) -> tuple[jax.Array, jax.Array]:
        """Noise-free (frame [47], extras [35]) from qpos/qvel and info (no forward)."""
        return sto.observe(self, data, info)

    # ------------------------------------------------------------------ reset
    def reset(self, key: jax.Array) -> State:
        """A fresh episode. Cheap (runs for every env every step under auto-reset): one
        uniform draw for q, q̇, motor gains, command and noise; no `mjx.forward`."""
        k_info, k_dr, k_u = jax.random.split(key, 3)
        cfg = self.config
        n = self.reset_uniforms + 3 + FRAME_SPEC.size + self.task_uniforms
        data, legged, rest = self.reset_state(k_dr, jax.random.uniform(k_u, (n,)),
                                              CYBERDOG2.pose("sit"), cfg.base_z)
        u_cmd, u_noise, u_task = jnp.split(rest, [3, 3 + FRAME_SPEC.size])
        data, task_info = self._reset_task(data, u_task)
        shared = {"step": jnp.zeros((), jnp.int32),
                  "cl": jnp.asarray(cfg.cl_init if self._curriculum else 1.0, float),
                  "cmd_range": self._initial_cmd_range()}
        info = self.info_spec.build({**task_info,
            **legged, "key": k_info, "t": jnp.zeros((), jnp.int32),
            "clock": jnp.asarray(cfg.init_clock % 1.0, lg.default_float()), "shared": shared,
            "cmd": self._sample_cmd(u_cmd, lg.heading(data.qpos[3:7]), shared["cmd_range"]),
            **self.stand.reset_info(data),
            "ep_track_lin": jnp.zeros(()), "final_track_lin": jnp.zeros(()),
        })
        return self.first_state(data, info, u_noise,
                                (*_EVAL_KEYS, *_TERM_KEYS, *self.stand.end_keys(_CAUSES),
                                 *self.extra_metrics))

    extra_metrics: tuple[str, ...] = ()
    """A subclass's further ``metrics`` keys (zeros at reset, set by its `step`)."""

    def _reset_task(self, data, u: jax.Array) -> tuple[object, dict]:
        """A subclass's hook: the reset physics state and its own info entries, from its
        ``task_uniforms`` draws ``u``; stand_turn has none."""
        return data, {}

    def _initial_cmd_range(self) -> jax.Array:
        """``[4]`` the command ranges (vx lo, hi, vy lo, hi) at the start of training."""
        vx = self.config.vx_range
        return jnp.array([-vx, vx, 0.0, 0.0])

    def carry_over(self, old: State, new: State) -> State:
        """Also carries the finished episode's tracking sum (command curriculum) and
        re-derives vx, vy from the carried command ranges (`LeggedEnv.carry_over` keeps
        DR, the shared curricula and the derived physics fields)."""
        new = super().carry_over(old, new)
        info = {**new.info, "final_track_lin": old.info["ep_track_lin"]}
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
        cfg, info = self.config, state.info
        sim = self.simulate(state, action)
        key, k_u = jax.random.split(info["key"])
        u_cmd, u_push, u_noise = jnp.split(jax.random.uniform(k_u, (5 + FRAME_SPEC.size,)),
                                           [3, 5])
        t = info["t"] + 1
        shared = {**info["shared"], "step": info["shared"]["step"] + 1}
        k = self.kinematics(sim)
        cmd = info["cmd"]
        if self._resample:
            resample = t % cfg.resample_steps == 0
            new = self._sample_cmd(u_cmd, k.heading, shared["cmd_range"])
            cmd = jax.tree.map(lambda n, o: jnp.where(resample, n, o), new, cmd)
        nxt = {
            **info, **sim.info, "key": key, "t": t, "shared": shared, "cmd": cmd,
            "clock": jnp.mod(info["clock"] + 2.5 * self.dt, 1.0),
            **self.stand.step_info(info, t, sim, k),
        }
        hf = self.terrain_height(info, k.feet[:, :2])
        causes = self.stand.terminations(t, sim, k, hf)
        terminated = jnp.any(jnp.stack(list(causes.values())))

        c = lg.upright_cos(k.quat, cfg.upright_vec)
        err_h = lg.wrap_angle(cmd["heading"] - k.heading)
        terms = self._reward_terms(info, nxt, c, err_h, sim, k, hf)
        reward = jnp.maximum(sum(terms.values()), 0.0)
        metrics = {f"reward/{name}": v for name, v in terms.items()}
        metrics.update({
            "eval/heading_error": jnp.abs(err_h), "eval/pos_power": sim.pos_power,
            "eval/speed_xy": jnp.linalg.norm(sim.data.qvel[0:2]),
            "eval/upright": (c > 0.9).astype(c.dtype),
            "eval/rear_height": sim.data.qpos[2] - jnp.mean(hf[2:]),
        })
        metrics.update({f"term/{n}": v.astype(reward.dtype) for n, v in causes.items()})
        metrics.update(self.stand.end_metrics(t, terminated, causes, k, reward.dtype))

        ep_lin = jnp.where(t == 1, 0.0, info["ep_track_lin"]) + terms["tracking_lin_vel"]
        nxt = {**nxt, "ep_track_lin": ep_lin, "final_track_lin": ep_lin}
        return self.next_state(state, sim.data, nxt, u_noise, reward, terminated, metrics,
                               data=self.push(sim.data, u_push, shared["step"]))

    def _reward_terms(self, prev, nxt, c, err_h, sim: lg.Simulated, k: lg.Kinematics,
                      hf: jax.Array) -> dict[str, jax.Array]:
        """Every reward term × its curriculum scale × dt (`rewards.scale_terms`), from the
        previous info, the step's new info entries, the upright cosine, the heading error
        and the terrain height under each foot ``hf [L]``: the shared terms
        (`RearStand.reward_terms`) and stand_turn's feet clearance and tracking; heights
        are above the terrain (the base's above the mean under the rear feet), as the
        reference's."""
        t, cmd, clock = nxt["t"], nxt["cmd"], nxt["clock"]
        z = sim.data.qpos[2] - jnp.mean(hf[2:])
        gate = (c > 0.9) * (jnp.clip(z, 0.25, 0.35) - 0.25) / 0.1
        v_yaw = lg.quat_rotate_inv(lg.yaw_quat(k.quat), sim.data.qvel[0:3])
        raw = {
            **self.stand.reward_terms(prev, nxt, sim, k, hf, c, z),
            "feet_clearance_cmd_linear": rw.r_feet_clearance(
                k.feet[2:, 2], jnp.stack([clock, clock + 0.5]), t, hf[2:]),
            "tracking_lin_vel": jnp.exp(-((cmd["vx"] - v_yaw[0]) ** 2
                                          + (cmd["vy"] - v_yaw[1]) ** 2) / 0.05) * gate,
            "tracking_ang_vel": jnp.exp(-((err_h / jnp.pi) ** 2) / 0.05) * gate,
        }
        return rw.scale_terms(raw, self.config.reward_scales, self.dt, nxt["shared"]["cl"])

    # ------------------------------------------------------------------ curricula
    def update_shared(self, state: State) -> State:
        """Reward and command curricula from batch statistics (leaves ``[B, ...]``)."""
        if not self._curriculum:
            return state
        cfg = self.config
        sh = state.info["shared"]
        cl, done = rs.reward_curriculum(state, cfg.cl_step)
        step = sh["step"][0]
        n = jnp.sum(done)
        lin = jnp.sum(done * state.info["final_track_lin"]) / jnp.maximum(n, 1.0)
        good = lin / cfg.episode_length > 0.8 * cfg.reward_scales.tracking_lin_vel * self.dt
        widen = (step % cfg.episode_length == 0) & (n > 0) & good
        rng = sh["cmd_range"][0]
        rng = jnp.where(widen, widen_ranges(rng, cfg.widen_vy, cfg.max_curriculum), rng)
        b = done.shape[0]
        new_sh = {**sh, "cl": jnp.broadcast_to(cl, (b,)),
                  "cmd_range": jnp.broadcast_to(rng, (b, 4))}
        return state.replace(info={**state.info, "shared": new_sh})


def widen_ranges(rng: jax.Array, widen_vy: bool, lim: float) -> jax.Array:
    """The reference's command-curriculum step on ``rng [4]`` (vx lo, hi, vy lo, hi): each
    lower bound −0.2 clipped to [−lim, 0], each upper +0.2 clipped to [0, lim]; vy only
    with ``widen_vy``."""
    grow = jnp.array([-0.2, 0.2, -0.2, 0.2]) * jnp.array([1, 1, widen_vy, widen_vy])
    lo = jnp.array([-lim, 0.0, -lim, 0.0])
    hi = jnp.array([0.0, lim, 0.0, lim])
    return jnp.clip(rng + grow, lo, hi)


def make_env(config: StandTurnConfig, *, randomize: bool = True) -> StandTurn:
    """Registry factory: ``symmrl.envs.make("stand_turn", ...)``."""
    return StandTurn(config, randomize=randomize)


TASK = TaskSpec(make_env, StandTurnConfig, PROTOCOL)
"""The registry's entry (`symmrl.envs.registry`): factory, config, eval protocol."""
