"""dribble's ball-floor restitution, through MuJoCo's soft contact (the reference's tiles
have PhysX restitution U(0, 1), which MuJoCo has no coefficient for).

A MuJoCo contact is a spring-damper on the penetration: with a direct ``solref =
(−stiffness, −damping)`` the normal acceleration in contact is ``a = (1 − D)·a0 + D·aref``,
``aref = −(damping/dmax)·v − (stiffness/dmax)·r`` (at a depth past ``solimp``'s width,
where the impedance is ``dmax``), and ``D`` the contact's effective impedance
(`normal_impedance`: for a pyramidal cone it falls with the friction, to 0.5 at μ 2.5).
`contact_solref` divides ``D`` out, so that every ball mass and friction gets the same
spring, ``K = STIFFNESS`` (MuJoCo's default time constant 0.02 s) and ``B = 2ζ√K``. A
damped spring whose force cannot pull bounces back with a coefficient of restitution
that falls with the damping ratio ζ; the one MJX gives at the task's 5 ms step was
measured (`drop`, `bounce_coefficient`; ``benchmarks/ball_bounce.py --calibrate``) and is
tabulated in `ZETA_KNOTS`, `BOUNCE_KNOTS`; `damping_ratio` inverts it, and
`bounce_solref` is the whole mapping restitution → solref. docs/deviations.md §36 has
the measurements.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

__all__ = ["BOUNCE_KNOTS", "STIFFNESS", "ZETA_KNOTS", "BounceContact", "bounce_coefficient",
           "bounce_solref", "contact_solref", "damping_ratio", "drop", "drop_model",
           "normal_impedance", "physx_restitution"]

STIFFNESS = 2500.0
"""The ball-floor contact's effective stiffness K, 1/s² (per unit mass): ω = 50 rad/s, the
stiffness of MuJoCo's default solref (0.02, 1). A stiffer spring sinks the ball less
(6.5 cm at e 0.9 from a 0.5 m drop here) but is resolved by fewer 5 ms substeps."""
ZETA_KNOTS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65,
              0.7, 0.75, 0.8, 1.0)
"""Damping ratios ζ of the calibration (B = 2ζ√K); past 0.8 the ball no longer leaves
the floor after a 0.5 m drop (0.85 measured 0 already), and e = 0 takes ζ = 1."""
BOUNCE_KNOTS = (1.017, 0.871, 0.748, 0.645, 0.558, 0.484, 0.42, 0.364, 0.314, 0.27, 0.23,
                0.193, 0.158, 0.123, 0.083, 0.041, 0.01, 0.0)
"""The measured bounce coefficient at each ζ of `ZETA_KNOTS`: MJX, 5 ms steps, the ball
(0.207 kg, μ 1.675) dropped from 11 heights of 0.4-0.6 m, the mean (``python
benchmarks/ball_bounce.py --calibrate`` prints them)."""


def physx_restitution(e_a, e_b):
    """PhysX's default combine mode (average) of two restitution coefficients: the
    contact's coefficient (the reference's ball, 0, on a tile of U(0, 1): U(0, 0.5))."""
    return 0.5 * (e_a + e_b)


def damping_ratio(e: jax.Array) -> jax.Array:
    """The damping ratio ζ whose measured bounce is ``e`` (piecewise linear between the
    calibration's knots; ``e`` ≤ 0 → 1, an inelastic contact; e ≥ 1.017 → 0)."""
    return jnp.interp(e, jnp.asarray(BOUNCE_KNOTS[::-1]), jnp.asarray(ZETA_KNOTS[::-1]))


@dataclasses.dataclass(frozen=True)
class BounceContact:
    """The static numbers of a ball-plane contact pair that set its effective impedance."""

    dmax: float
    """the pair's ``solimp[1]``, the impedance past the transition width"""
    invweight: float
    """the ball's ``body_invweight0`` (translation), computed by MuJoCo at its nominal
    mass and not updated for the per-env mass"""
    pyramidal: bool
    """the model's friction cone"""
    impratio: float
    """the model's ``opt.impratio``"""

    @classmethod
    def of(cls, mj: mujoco.MjModel, pair: int, ball_body: int) -> BounceContact:
        """From a compiled model, its ball-floor pair and the ball's body id."""
        return cls(float(mj.pair_solimp[pair, 1]), float(mj.body_invweight0[ball_body, 0]),
                   mj.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL, float(mj.opt.impratio))


def normal_impedance(mass, friction, c: BounceContact):
    """The effective impedance D of the ball's normal contact direction at depth.

    Every row of the contact has the regulariser R = (1 − d)/d·w (d = dmax). MuJoCo's
    pyramidal rows, the edges n ± μ t, share w = invweight·(1 + μ²)·2μ²/impratio, and
    their inverse inertia summed over the edges is 4/m along the normal of a ball (whose
    normal passes through its centre), so D = 4/m / (4/m + R); the elliptic cone's normal
    row has w = invweight and inverse inertia 1/m. (Exact while no edge force is
    clamped at 0, i.e. unless the ball slides.)
    """
    w = c.invweight
    if c.pyramidal:
        w = w * (1 + friction ** 2) * 2 * friction ** 2 / c.impratio / 4
    return 1.0 / (1.0 + (1 - c.dmax) / c.dmax * mass * w)


def contact_solref(zeta, mass, friction, c: BounceContact) -> jax.Array:
    """``[2]`` the direct solref ``(−stiffness, −damping)`` that gives the ball (``mass``
    kg, pair friction ``friction``) the spring K = `STIFFNESS`, B = 2ζ√K."""
    scale = c.dmax / normal_impedance(mass, friction, c)
    return -scale * jnp.stack([jnp.full_like(zeta, STIFFNESS), 2 * zeta * STIFFNESS ** 0.5])


def bounce_solref(e, mass, friction, c: BounceContact) -> jax.Array:
    """``[2]`` the direct solref under which the ball bounces with coefficient ``e`` (the
    whole mapping: `damping_ratio` of ``e``, then `contact_solref`)."""
    return contact_solref(damping_ratio(e), mass, friction, c)


# ---------------------------------------------------------------------- measuring it
def drop_model(scene_path: str, robot_root: str, options: mujoco.MjModel) -> mujoco.MjModel:
    """The scene at ``scene_path`` without the robot (the body ``robot_root`` and its
    subtree): the floor, the ball and their contact pair, with the physics options
    (timestep, solver, iterations, cone, ...) of the model ``options`` (the task's)."""
    spec = mujoco.MjSpec.from_file(scene_path)
    spec.delete(spec.body(robot_root))
    m = spec.compile()
    for f in ("timestep", "impratio", "tolerance", "ls_tolerance", "iterations",
              "ls_iterations", "integrator", "cone", "jacobian", "solver", "disableflags",
              "enableflags"):
        setattr(m.opt, f, getattr(options.opt, f))
    m.opt.gravity[:] = options.opt.gravity
    return m


def drop(mj: mujoco.MjModel, solref, mass, friction, height, seconds: float = 1.0):
    """Drops the ball of a `drop_model` from rest, its bottom ``height`` m above the
    floor, in MJX: per row of ``solref [B, 2]`` (the pair's), ``mass [B]`` (kg, inertia
    scaled with it), ``friction [B]`` (the pair's sliding friction), ``height [B]``.

    Returns:
      ``(z, vz)``, both ``[B, T]`` (T = seconds / timestep): the ball's centre height and
      vertical velocity after each step.
    """
    body = mj.body("ball").id
    q = int(mj.jnt_qposadr[mj.body_jntadr[body]])
    dof = int(mj.jnt_dofadr[mj.body_jntadr[body]])
    radius = float(mj.geom_size[mj.body_geomadr[body], 0])
    m0 = mjx.put_model(mj)
    inertia = np.asarray(mj.body_inertia[body]) / mj.body_mass[body]

    def one(sr, ms, mu, h):
        m = m0.tree_replace({
            "pair_solref": m0.pair_solref.at[0].set(sr),
            "pair_friction": m0.pair_friction.at[0, :2].set(mu),
            "body_mass": m0.body_mass.at[body].set(ms),
            "body_inertia": m0.body_inertia.at[body].set(jnp.asarray(inertia) * ms)})
        d = mjx.make_data(m)
        d = d.replace(qpos=d.qpos.at[q + 2].set(radius + h))

        def substep(d, _):
            d = mjx.step(m, d)
            return d, (d.qpos[q + 2], d.qvel[dof + 2])

        return jax.lax.scan(substep, d, None, length=round(seconds / mj.opt.timestep))[1]

    args = [jnp.asarray(a, jnp.float32) for a in (solref, mass, friction, height)]
    return jax.device_get(jax.jit(jax.vmap(one))(*args))


def bounce_coefficient(z: np.ndarray, vz: np.ndarray, radius: float, g: float = 9.81):
    """``(e, v_in, depth)`` of the first impact of a `drop` trajectory (``z``, ``vz``
    ``[T]``): rebound speed / impact speed, both at the floor (from the last step before
    the ball touches and the first after it leaves, by the free flight's energy), and the
    deepest penetration, m. e = 0 if the ball does not leave the floor."""
    z, vz = np.asarray(z, np.float64), np.asarray(vz, np.float64)
    h = z - radius
    touching = h < 0
    if not touching.any() or touching[0]:
        raise ValueError("the ball must start above the floor and touch it")
    i0 = int(np.argmax(touching))
    v_in = np.sqrt(vz[i0 - 1] ** 2 + 2 * g * h[i0 - 1])
    left = ~touching[i0:]
    e = 0.0
    if left.any():
        i1 = i0 + int(np.argmax(left))
        e = float(np.sqrt(vz[i1] ** 2 + 2 * g * h[i1]) / v_in)
    return e, float(v_in), float(-h.min())
