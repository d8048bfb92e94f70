"""How a robot's joint torques come from its PD targets: the actuator hook.

`symmrl.envs.legged.physics_step` asks the robot's `Actuator` twice per policy step:
`Actuator.prepare` writes what stays fixed over the step into the ``mjx.Model`` (servo
gains), and `Actuator.control` turns each substep's joint targets into ``data.ctrl``,
carrying the actuator's own state (e.g. an error history) from substep to substep and,
through ``info["actuator"]``, from step to step.

* `PDServo` (every robot's default): the model's ``<position>`` servos evaluate
  ``τ = clip(s (Kp kp_f (target + offset − q) − Kd kd_f q̇), ±limit)`` themselves at
  every substep (``ctrl = target + offset``); ``s`` is the motor strength and ``offset``
  the motor offset, when the DR draws them (`symmrl.envs.robots.base.DRConfig`). No state.
* `ActuatorNet`: a learned actuator model (the reference's Go1 ``unitree_go1.pt`` is
  one): per joint an MLP over ``[e_t, e_t−1, e_t−2, q̇_t, q̇_t−1, q̇_t−2]`` with
  ``e = q − target + offset``, output × motor strength; the servos become pass-through
  (gain 1, no bias), so ``ctrl`` is the torque and the model's ``forcerange`` clips it.
  Its state is the last two errors and velocities. Load weights with `ActuatorNet.load`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs.info_spec import InfoSpec, InfoTerm

if TYPE_CHECKING:
    from symmrl.envs.robots.base import Robot

__all__ = ["ACTIVATIONS", "Actuator", "ActuatorNet", "PDServo"]


class Actuator:
    """The hook's interface; `PDServo` and `ActuatorNet` implement it."""

    def info_spec(self, robot: Robot) -> InfoSpec:
        """The state carried in ``info["actuator"]`` with its mirror (empty: none)."""
        return InfoSpec(())

    def init_state(self, robot: Robot) -> dict[str, jax.Array]:
        """The state at an episode start."""
        return {}

    def prepare(self, robot: Robot, model: Any, motor: Mapping[str, jax.Array]) -> Any:
        """``model`` (an ``mjx.Model``) set up for one policy step of ``motor`` factors."""
        raise NotImplementedError

    def control(self, robot: Robot, state: dict, target: jax.Array, q: jax.Array,
                qd: jax.Array, motor: Mapping[str, jax.Array]) -> tuple[dict, jax.Array]:
        """``(state, ctrl [J])`` for one substep from the joint targets and ``q``, ``q̇``."""
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class PDServo(Actuator):
    """The model's position servos run the PD law (`Robot.pd_torque`); stateless."""

    def prepare(self, robot, model, motor):
        kp_f, kd_f = motor["kp_f"], motor["kd_f"]
        if "strength" in motor:
            kp_f, kd_f = kp_f * motor["strength"], kd_f * motor["strength"]
        return robot.set_pd_gains(model, kp_f, kd_f)

    def control(self, robot, state, target, q, qd, motor):
        return state, (target + motor["offset"] if "offset" in motor else target)


ACTIVATIONS = {"softsign": jax.nn.soft_sign, "elu": jax.nn.elu, "tanh": jnp.tanh}
"""Hidden activations an `ActuatorNet` may use (the reference's Go1 net: softsign)."""


@dataclasses.dataclass(frozen=True, eq=False)
class ActuatorNet(Actuator):
    """A learned actuator: one MLP shared by all joints, applied per joint.

    Attributes:
      kernels, biases: the layers' weights, ``[in, out]`` and ``[out]``; the first layer
        has 6 inputs ``[e_t, e_t−1, e_t−2, q̇_t, q̇_t−1, q̇_t−2]``, the last 1 output (N m).
      activation: the hidden activation, a key of `ACTIVATIONS`.
    """

    kernels: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activation: str = "softsign"

    def __post_init__(self):
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"unknown actuator-net activation {self.activation!r}; choose one "
                             f"of: {', '.join(ACTIVATIONS)}")
        if len(self.kernels) != len(self.biases) or not self.kernels:
            raise ValueError(f"{len(self.kernels)} kernels and {len(self.biases)} biases")
        shapes = [np.shape(k) for k in self.kernels]
        if shapes[0][0] != 6 or shapes[-1][1] != 1 or any(
                a[1] != b[0] for a, b in zip(shapes, shapes[1:])):
            raise ValueError(f"actuator-net kernels must chain 6 -> ... -> 1, got {shapes}")

    @classmethod
    def load(cls, path: str, activation: str = "softsign") -> ActuatorNet:
        """From an ``.npz`` with ``kernel_0, bias_0, kernel_1, ...`` (``[in, out]`` kernels)."""
        with np.load(path) as f:
            n = sum(1 for k in f.files if k.startswith("kernel_"))
            return cls(tuple(f[f"kernel_{i}"] for i in range(n)),
                       tuple(f[f"bias_{i}"] for i in range(n)), activation)

    def info_spec(self, robot):
        return InfoSpec((
            InfoTerm("err", robot.joint_rep, "[2, J] e_t−1, e_t−2 (e = q − target + offset)"),
            InfoTerm("vel", robot.joint_rep, "[2, J] q̇_t−1, q̇_t−2"),
        ))

    def init_state(self, robot):
        z = jnp.zeros((2, robot.num_joints))
        return {"err": z, "vel": z}

    def prepare(self, robot, model, motor):
        gain = jnp.asarray(model.actuator_gainprm).at[:, 0].set(1.0)
        bias = jnp.asarray(model.actuator_biasprm).at[:, 0:3].set(0.0)
        return model.replace(actuator_gainprm=gain, actuator_biasprm=bias)

    def torque(self, x: jax.Array) -> jax.Array:
        """The MLP on per-joint inputs ``x [..., 6]`` -> ``[...]`` (N m, before strength)."""
        act = ACTIVATIONS[self.activation]
        for i, (k, b) in enumerate(zip(self.kernels, self.biases)):
            x = x @ jnp.asarray(k, x.dtype) + jnp.asarray(b, x.dtype)
            if i < len(self.kernels) - 1:
                x = act(x)
        return x[..., 0]

    def control(self, robot, state, target, q, qd, motor):
        e = q - target + (motor["offset"] if "offset" in motor else 0.0)
        x = jnp.stack([e, state["err"][0], state["err"][1], qd, state["vel"][0],
                       state["vel"][1]], axis=-1)
        tau = self.torque(x) * motor.get("strength", 1.0)
        state = {"err": jnp.stack([e, state["err"][0]]), "vel": jnp.stack([qd, state["vel"][0]])}
        return state, tau
