"""The dribble ball's bounce in MJX: measured coefficient of restitution vs the target.

The task's scene without the robot (`symmrl.envs.dribble_bounce.drop_model`: floor, ball,
their contact pair; the env's 5 ms step and solver), the ball dropped from rest with its
bottom at a height h; e = rebound speed / impact speed at the floor. Default: the table
of docs/deviations.md §36, for target e in {0, 0.25, 0.5, 0.75, 0.9} under
`bounce_solref`:

  * h = 0.5 m (impact 3.1 m/s), the nominal ball (0.207 kg) on the nominal tile
    (contact μ 1.675);
  * the range over ball masses {0.159, 0.254} kg × contact μ {0.85, 2.5} (the task's
    extremes), h = 0.5 m;
  * the range over h in 0.2-0.6 m (21 heights), and slow impacts, h = 0.05 m (1 m/s)
    and 0.02 m (0.63 m/s), nominal ball; the deepest penetration of all;
  * the plain linear-spring formula e = exp(−ζπ/√(1 − ζ²)) for comparison (h = 0.5 m).

``--calibrate`` measures e at every ζ of `ZETA_KNOTS` (mean over 11 heights of 0.4-0.6 m,
the nominal ball) and prints `BOUNCE_KNOTS`.

  python benchmarks/ball_bounce.py [--calibrate]
"""

from __future__ import annotations

import argparse
import itertools
import time

import jax.numpy as jnp
import numpy as np

import symmrl  # noqa: F401  (XLA flag, quiet MJX import)
import symmrl.envs as E
from symmrl.envs import dribble as dr
from symmrl.envs import dribble_bounce as bounce

TARGETS = (0.0, 0.25, 0.5, 0.75, 0.9)
MASS, MU = 0.207, 1.675


def _setup():
    env = E.make("dribble")
    mj = bounce.drop_model(env.robot.scene_path("ball"), "trunk", env.mj_model)
    radius = float(mj.geom_size[mj.geom("ball").id, 0])
    return env, mj, radius


def _measure(mj, radius, solrefs, mass, mu, h):
    z, vz = bounce.drop(mj, solrefs, mass, mu, h)
    return np.array([bounce.bounce_coefficient(z[i], vz[i], radius) for i in range(len(h))])


def calibrate():
    env, mj, radius = _setup()
    rows = list(itertools.product(bounce.ZETA_KNOTS, np.linspace(0.4, 0.6, 11)))
    zeta, h = map(np.array, zip(*rows))
    n = len(rows)
    sr = np.stack([bounce.contact_solref(jnp.float32(z), MASS, MU, env.bounce) for z in zeta])
    e = _measure(mj, radius, sr, np.full(n, MASS), np.full(n, MU), h)[:, 0]
    e = e.reshape(len(bounce.ZETA_KNOTS), -1)
    for z, r in zip(bounce.ZETA_KNOTS, e, strict=True):
        print(f"zeta {z:.2f}: e mean {r.mean():.3f}, min {r.min():.3f}, max {r.max():.3f}")
    print("BOUNCE_KNOTS =", tuple(round(float(x), 3) for x in e.mean(axis=1)))


def table():
    env, mj, radius = _setup()
    t0 = time.time()
    extremes = list(itertools.product((0.159, 0.254), (0.85, 2.5)))
    heights = [round(float(h), 2) for h in np.linspace(0.2, 0.6, 21)] + [0.05, 0.02]
    grid = [(e, m, u, 0.5) for e in TARGETS for m, u in extremes]
    grid += [(e, MASS, MU, h) for e in TARGETS for h in heights]
    target, mass, mu, h = map(np.array, zip(*grid))
    sr = np.stack([bounce.bounce_solref(jnp.float32(e), m, u, env.bounce)
                   for e, m, u in zip(target, mass, mu, strict=True)])
    res = dict(zip(grid, _measure(mj, radius, sr, mass, mu, h), strict=True))
    # the linear formula's ζ (no calibration), nominal ball, h = 0.5
    lin = [min(1.0, -np.log(max(e, 1e-9)) / np.sqrt(np.pi ** 2 + np.log(max(e, 1e-9)) ** 2))
           for e in TARGETS]
    sr_lin = np.stack([bounce.contact_solref(jnp.float32(z), MASS, MU, env.bounce) for z in lin])
    e_lin = _measure(mj, radius, sr_lin, np.full(len(lin), MASS), np.full(len(lin), MU),
                     np.full(len(lin), 0.5))[:, 0]
    print(f"measured in {time.time() - t0:.0f} s; the task's pair solref for the nominal "
          f"ball on a nominal tile (e 0.25): {np.asarray(dr.Dribble.ball_solref(env, _info()))}")
    print("| target e | e, h 0.5 m | masses × μ, h 0.5 m | h 0.2-0.6 m | h 0.05 m | "
          "h 0.02 m | depth, cm | linear formula, h 0.5 m |")
    print("|---|---|---|---|---|---|---|---|")
    for i, e in enumerate(TARGETS):
        ext = [res[(e, m, u, 0.5)][0] for m, u in extremes]
        mid = [res[(e, MASS, MU, hh)][0] for hh in heights[:21]]
        depth = max(r[2] for g, r in res.items() if g[0] == e)
        print(f"| {e:.2f} | {res[(e, MASS, MU, 0.5)][0]:.3f} | {min(ext):.3f}-{max(ext):.3f} "
              f"| {min(mid):.3f}-{max(mid):.3f} | {res[(e, MASS, MU, 0.05)][0]:.3f} | "
              f"{res[(e, MASS, MU, 0.02)][0]:.3f} | {100 * depth:.1f} | {e_lin[i]:.3f} |")


def _info():
    """A minimal info for `Dribble.ball_solref`: the nominal ball on a nominal tile."""
    return {"ball": {"mass": jnp.float32(MASS / dr.BALL_MASS)},
            "ball_tile": {"friction": jnp.float32(2 * MU - dr.BALL_FRICTION),
                          "restitution": jnp.float32(0.5)}}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calibrate", action="store_true",
                   help="measure e at each ZETA_KNOTS and print BOUNCE_KNOTS")
    args = p.parse_args(argv)
    calibrate() if args.calibrate else table()


if __name__ == "__main__":
    main()
