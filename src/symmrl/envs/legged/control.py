"""Control: the per-substep PD loop with the reference's action delay, and pushes.

The robot's actuator hook (`symmrl.envs.robots.actuator`) turns the joint target of the
delayed action into ``ctrl``: for the default `PDServo`, ``ctrl`` is the target and the
MuJoCo ``<position>`` servos evaluate the PD law at every substep. The delay is the reference's (SymmLoco's ``legged_robot.py``: a
7-deep action buffer, a per-leg lag of 6 substeps in swing and 1 in stance, growing by
at most 1 per substep).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from mujoco import mjx

from symmrl.envs.info_spec import InfoSpec, InfoTerm
from symmrl.envs.legged.ids import RobotIds
from symmrl.envs.robots.base import Robot


def delay_info_spec(robot: Robot) -> InfoSpec:
    return InfoSpec((
        InfoTerm("buf", robot.joint_rep, "[depth, J] the last actions, newest last"),
        InfoTerm("lag", robot.joint_perm_rep, "[J] int32 current lag, substeps"),
    ))


def init_delay(robot: Robot, q: jax.Array) -> dict[str, jax.Array]:
    """Delay state at reset: the buffer filled with the action whose targets are ``q``
    (``robot.delay.fill == "targets"``) or zeros (``"zero"``), and stance lags."""
    a = robot.action_for_targets(q) if robot.delay.fill == "targets" else jnp.zeros_like(q)
    return {"buf": jnp.tile(a[None], (robot.delay.depth, 1)),
            "lag": jnp.full((robot.num_joints,), robot.delay.lag_stance, jnp.int32)}


def delay_push(robot: Robot, delay: dict, action: jax.Array, feet_z: jax.Array,
               terrain_z: jax.Array | float = 0.0) -> tuple[dict, jax.Array]:
    """One substep of the reference delay; returns the new state and the applied action.

    The action enters the buffer (newest last). Each leg's lag is ``lag_swing`` substeps
    if its foot centre is above terrain + foot radius (swing), else ``lag_stance``; the
    lag may grow by at most 1 per substep. ``feet_z`` ``[L]``; the lag repeats per joint
    of the leg.
    """
    spec = robot.delay
    buf = jnp.concatenate([delay["buf"][1:], action[None]], axis=0)
    swing = feet_z > terrain_z + robot.foot_radius
    per_leg = robot.num_joints // len(robot.legs)
    target = jnp.repeat(jnp.where(swing, spec.lag_swing, spec.lag_stance),
                        per_leg).astype(jnp.int32)
    lag = jnp.minimum(target, delay["lag"] + 1)
    applied = jnp.take_along_axis(buf, (spec.depth - 1 - lag)[None], axis=0)[0]
    return {"buf": buf, "lag": lag}, applied


def physics_step(robot: Robot, model: mjx.Model, data: mjx.Data, action: jax.Array,
                 delay: dict, motor: dict, feet_z: jax.Array, ids: RobotIds,
                 actuator: dict | None = None,
                 terrain: Callable[[jax.Array], jax.Array] | None = None):
    """Runs the ``robot.n_substeps`` substeps of one policy step with the delayed PD law.

    With the default actuator (`PDServo`), ``ctrl`` is the joint *target* ``q0 +
    action_scales·a_delayed`` (+ the motor offset) and each ``mjx.step`` evaluates ``τ =
    clip(Kp kp_f (target − q) − Kd kd_f q̇, ±limit)`` with that substep's q, q̇
    (``actuator_force``); ``implicitfast`` integrates the kv term implicitly. Another
    ``robot.actuator`` sets ``ctrl`` its own way (`symmrl.envs.robots.actuator`).

    Args:
      model: this env's (randomized) model; the actuator's gains are written here.
      data: physics state.
      action: ``[J]`` policy action. delay: `init_delay` state. motor: motor factors
        (`symmrl.envs.legged.motor_from_uniform`).
      feet_z: ``[L]`` foot heights above the terrain known before the first substep (MJX
        computes body positions at the start of each ``mjx.step``, so they lag the state
        by one substep).
      actuator: the actuator's state (``info["actuator"]``); None for a stateless one.
      terrain: ``xy [L, 2] -> [L]`` terrain height under the feet, for the swing test;
        None: the floor z = 0.

    Returns:
      (data, delay, feet_z, aux) with aux = {"tau": last substep torques [J],
      "pos_power": Σ_substeps Σ_joints relu(τ·q̇) [], "applied": last applied action,
      "actuator": the actuator's new state (None for a stateless one)}.
    """
    act = robot.actuator
    model = act.prepare(robot, model, motor)
    state0 = {} if actuator is None else actuator

    def sub(carry, _):
        d, dl, fz, st = carry
        dl, applied = delay_push(robot, dl, action, fz)
        qd = d.qvel[ids.dadr]
        st, ctrl = act.control(robot, st, robot.joint_targets(applied), d.qpos[ids.qadr], qd,
                               motor)
        d = mjx.step(model, d.replace(ctrl=ctrl))
        tau = d.actuator_force  # the law at this substep's (q, q̇), clipped
        fz = d.xpos[ids.feet, 2]
        if terrain is not None:
            fz = fz - terrain(d.xpos[ids.feet, :2])
        return (d, dl, fz, st), (tau, jnp.sum(jax.nn.relu(tau * qd)), applied)

    (data, delay, feet_z, state), (tau, power, applied) = jax.lax.scan(
        sub, (data, delay, feet_z, state0), None, length=robot.n_substeps)
    return data, delay, feet_z, {"tau": tau[-1], "pos_power": jnp.sum(power),
                                 "applied": applied[-1],
                                 "actuator": None if actuator is None else state}


def push(u: jax.Array, qvel: jax.Array, max_v: float) -> jax.Array:
    """Root-velocity kick: v_xy += U(±max_v) from ``u[:2]`` ~ U(0, 1) (PhysX pushes set
    the root velocity)."""
    kick = max_v * (2.0 * u[:2] - 1.0)
    return qvel + jnp.concatenate([kick, jnp.zeros(qvel.shape[0] - 2, qvel.dtype)])
