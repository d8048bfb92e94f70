"""The slope task's terrain: geometry, the incline's pose per env, and height queries.

The reference (SymmLoco ``legged_gym/utils/terrain.py``, ``sloped_terrain``, with
``c2_walkslope_config.py``) builds one trimesh of 6 rows (levels) × 20 columns of
8 × 8 m tiles with a 25 m border, from a heightfield of 0.1 m cells and 5 mm height
units. Tile (level i, column j) spans world x ∈ [8i, 8i + 8), y ∈ [8j, 8j + 8); columns
j < 10 are 2 m flat and then rise with rise/run s = 0.2·i/5 over the remaining 5.9 m
(to x = 7.9), columns j ≥ 10 are flat; the next tile starts again at height 0. Robots
spawn at (8i + 1.5, 8j + 4), facing +x (uphill), with y += U(±2) in training.

Here every env simulates its own tile in **tile-local coordinates**: x from the tile's
start, y from its centre line (spawn (1.5, U(±2))). The terrain is the floor plane
z = 0 and an inclined plane through (2, 0, 0) (``scene_slope.xml``); MuJoCo's planes
are half-spaces, so the solid is their union and the surface is ``max(0, s (x − 2))``
(`surface_height`). Each env writes its incline's pose into its own model
(`incline_pose`; a flat tile's incline goes 1 m below the floor). The surface depends
on x only, so it is symmetric under y → −y about the tile's centre line, y = 0 here:
the robot's mirror image (`LeggedEnv.mirror_state`) stands on a mirrored terrain.
What the tile model leaves out (docs/deviations.md, slope): the cliff at x = 7.9 (the
incline continues), the previous tile's cliff 1.5 m behind the spawn, and the
neighbouring columns (the terrain is the same at every y).

The rewards and terminations query the height as the reference's
``_get_heights_at_points`` does (`sampled_height`): the heightfield of this tile, in
5 mm units truncated as its ``sloped_terrain`` stores them, at the cell of the point
and the next cell in +x, the lower of the two (the reference's min of 3 samples; the
third, +y, is the same here).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["BORDER", "FLAT_LENGTH", "H_SCALE", "INCLINE_END", "MAX_SLOPE", "NUM_COLUMNS",
           "NUM_LEVELS", "SLOPED_COLUMNS", "SPAWN_X", "TILE", "V_SCALE", "incline_pose",
           "level_units", "sampled_height", "slope", "surface_height", "tile_origin"]

NUM_LEVELS = 6
"""Rows of tiles: level i has rise/run 0.2·i/5."""
NUM_COLUMNS = 20
"""Columns of tiles; an env keeps its column for good."""
SLOPED_COLUMNS = 10
"""Columns 0..9 have the incline (``terrain_proportions = [0.5, 0.5, 0]``); 10..19 are flat."""
TILE = 8.0
"""Tile length and width, m."""
BORDER = 25.0
"""Flat border around the tiles, m (drawing only)."""
FLAT_LENGTH = 2.0
"""Flat part at the start of each tile, m (20 cells): the incline starts at x = 2."""
INCLINE_END = 7.9
"""The reference's incline ends at x = 7.9 (the last cell), 5.9 m after its start."""
MAX_SLOPE = 0.2
"""Rise/run of the top level (11.31°)."""
SPAWN_X = 1.5
"""Spawn x in the tile, m (``env_origin_x = i * env_length + 1.5``)."""
H_SCALE = 0.1
"""Heightfield cell size, m."""
V_SCALE = 0.005
"""Heightfield height unit, m."""
BELOW = -1.0
"""z of a flat tile's incline plane: out of reach below the floor."""

_CELLS = int(TILE / H_SCALE)  # 80 cells per tile
_FLAT_CELLS = int(FLAT_LENGTH / H_SCALE)  # 20
LEVEL_UNITS = np.array([int((i / (NUM_LEVELS - 1)) * MAX_SLOPE * (H_SCALE / V_SCALE) * _CELLS)
                        for i in range(NUM_LEVELS)], np.int32)
"""The reference's ``max_height`` per level (height units over a tile), computed with its
float64 arithmetic: [0, 64, 128, 192, 256, 320], i.e. 64·level."""


def slope(level: jax.Array, column: jax.Array) -> jax.Array:
    """Rise/run of tile (level, column): 0.2·level/5 on sloped columns, else 0."""
    s = MAX_SLOPE * jnp.asarray(level) / (NUM_LEVELS - 1)
    return jnp.where(jnp.asarray(column) < SLOPED_COLUMNS, s, 0.0)


def level_units(level: jax.Array, column: jax.Array) -> jax.Array:
    """The reference's ``max_height`` of tile (level, column) in height units (int32)."""
    units = jnp.asarray(LEVEL_UNITS)[jnp.asarray(level)]
    return jnp.where(jnp.asarray(column) < SLOPED_COLUMNS, units, 0)


def surface_height(x: jax.Array, s: jax.Array) -> jax.Array:
    """The simulated surface ``max(0, s (x − 2))`` at tile-local x (any y), m."""
    return jnp.maximum(0.0, s * (x - FLAT_LENGTH))


def sampled_height(x: jax.Array, units: jax.Array) -> jax.Array:
    """Terrain height under tile-local x as the reference's rewards read it, m.

    Cell ``p = floor(x / 0.1)``; the heightfield value of cell p is
    ``max(0, trunc(units·(p − 20)/80))`` height units (``sloped_terrain``'s int16
    cast); the result is the lower of cells p and p + 1. Beyond the tile it continues
    the simulated incline (no cliff), as the physics does.

    Args:
      x: ``[...]`` tile-local x of the query points.
      units: the tile's `level_units` (broadcasts against ``x``).
    """
    p = jnp.floor(x / H_SCALE)
    u = jnp.asarray(units, x.dtype)

    def cell(q):
        return jnp.maximum(0.0, jnp.trunc(u * (q - _FLAT_CELLS) / _CELLS))

    return jnp.minimum(cell(p), cell(p + 1.0)) * V_SCALE


def incline_pose(s: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(pos [3], quat [4] wxyz)`` of the incline plane for rise/run ``s``: through
    (2, 0, 0), its normal (−sin θ, 0, cos θ) with θ = atan s (rotated by −θ about y);
    for s = 0 the plane goes to z = `BELOW`, so a flat tile has the floor only."""
    half = 0.5 * jnp.arctan(s)
    quat = jnp.stack([jnp.cos(half), jnp.zeros_like(s), -jnp.sin(half), jnp.zeros_like(s)])
    pos = jnp.stack([jnp.full_like(s, FLAT_LENGTH), jnp.zeros_like(s),
                     jnp.where(s > 0, 0.0, BELOW)])
    return pos, quat


def tile_origin(level: int, column: int) -> tuple[float, float]:
    """World (x, y) of a tile's local origin in the reference's layout (for drawing): the
    tile's start in x and its centre line in y."""
    return TILE * level, TILE * (column + 0.5)


def slope_degrees(level: int) -> float:
    """The incline's angle at ``level``, degrees (11.31 at level 5)."""
    return math.degrees(math.atan(MAX_SLOPE * level / (NUM_LEVELS - 1)))
