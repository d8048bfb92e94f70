"""`LeggedConfig`: the settings every legged task shares (physics, DR, pushes).

A task config subclasses it and adds its own fields, so ``make(task, physics="fast")``,
YAML ``env:`` sections and ``--env KEY=VALUE`` reach these settings by their plain
names. The subclass gives ``dr`` its default, its robot's ranges (`Robot.dr`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from symmrl.envs.robots.base import DRConfig

SOLVER_CONTACTS = ("all", "support")
SOLVERS = ("Newton", "CG")
PHYSICS_FIELDS = ("solver_contacts", "solver_iterations", "ls_iterations", "solver",
                  "armature")
"""The solver fields of `LeggedConfig` that a robot's physics profile sets."""
MATMUL_PRECISIONS = ("default", "float32")
"""`LeggedConfig.matmul_precision` values."""


@dataclasses.dataclass(frozen=True)
class LeggedConfig:
    """Physics, domain randomization and pushes (defaults: the reference's)."""

    dr: DRConfig
    """domain-randomization ranges (default: the robot's)"""
    physics: str = "reference"
    """physics profile (the robot's; CyberDog2: 'reference', or 'fast': CG 1 iteration,
    armature 0.005, support contacts, 2.4x faster, other dynamics). The solver fields
    below override it where set"""
    solver_contacts: str | None = None
    """None: the profile's. 'all': every robot-floor contact is solved (reference).
    'support': only the robot's support bodies' are (CyberDog2: the feet and rear
    knees); the other collision geoms' floor contacts are found geometrically
    (legged.floor_distance < 0) for terminations, penalties and the critic's flags, and
    those geoms pass through the floor (CyberDog2: 23 -> 6 solver contacts)"""
    solver_iterations: int | None = None
    """Newton iterations per physics step; None: the profile's, else the MJCF's <option> (2)"""
    ls_iterations: int | None = None
    """line-search iterations per Newton iteration; None: the profile's, else the MJCF's
    <option> (4)"""
    solver: str | None = None
    """constraint solver, 'Newton' or 'CG' (no Cholesky factorisation, cheaper
    iterations); None: the profile's, else the MJCF's <option> (Newton)"""
    armature: float | None = None
    """rotor inertia added to every leg joint, kg m^2 (not in the URDF or the reference:
    Isaac Gym's default is 0); None: the profile's, else the MJCF's (0). 0.005,
    Playground Go1's value, lets one iteration come to rest
    (assets/mjcf/cyberdog2/README.md)"""
    matmul_precision: str = "default"
    """matmul precision of the physics step alone (the nets keep JAX's default):
    'default' (JAX's: TF32 for float32 matmuls on A100/H100-class GPUs; exact on a
    CPU) or 'float32' (full float32, as the reference's PhysX; slower on such GPUs)"""
    push: bool = True
    """push all envs every push_interval steps"""
    push_interval: int = 250
    """steps between pushes"""
    push_vel: float = 0.2
    """push: v_xy += U(±push_vel), m/s"""

    def __post_init__(self):
        if self.solver_contacts is not None and self.solver_contacts not in SOLVER_CONTACTS:
            raise ValueError(f"solver_contacts must be None or one of {SOLVER_CONTACTS}, got "
                             f"{self.solver_contacts!r}")
        if self.solver is not None and self.solver not in SOLVERS:
            raise ValueError(f"solver must be None or one of {SOLVERS}, got {self.solver!r}")
        if self.matmul_precision not in MATMUL_PRECISIONS:
            raise ValueError(f"matmul_precision must be one of {MATMUL_PRECISIONS}, got "
                             f"{self.matmul_precision!r}")
        if self.armature is not None and not self.armature >= 0.0:
            raise ValueError(f"armature must be None or >= 0, got {self.armature!r}")
        for name in ("solver_iterations", "ls_iterations"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ValueError(f"{name} must be None or >= 1, got {v}")
        if not self.push_interval >= 1:
            raise ValueError(f"push_interval must be >= 1 steps (push=false turns pushes "
                             f"off), got {self.push_interval!r}")
        if not 0.0 <= self.push_vel < math.inf:
            raise ValueError(f"push_vel must be a finite speed >= 0 m/s, got {self.push_vel!r}")
        # every legged task stacks observation frames; 1: no stacking
        history = getattr(self, "history_length", 1)
        if not history >= 1:
            raise ValueError(f"history_length must be >= 1 frames (1: the current one "
                             f"only), got {history!r}")

    def solver_settings(self, profiles: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
        """The solver fields in effect: each set field, else the physics profile's value
        (from ``profiles``, the robot's), else None (the MJCF's)."""
        if self.physics not in profiles:
            raise ValueError(f"physics must be one of {tuple(profiles)}, got {self.physics!r}")
        profile = profiles[self.physics]
        return {k: getattr(self, k) if getattr(self, k) is not None else profile.get(k)
                for k in PHYSICS_FIELDS}
