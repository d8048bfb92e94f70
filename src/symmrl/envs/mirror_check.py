"""Checking that a MuJoCo model is mirror symmetric, and deriving its joint representation.

`check_mirror(mj_model)` reflects the model about the x-z plane of its root body
(``M = diag(1, -1, 1)`` in the root frame, at ``qpos0`` after ``mj_forward``) and checks
that every body of the root's subtree has a mirror partner: same mass, mirrored position,
COM and inertia (``I' = M I M``), mirrored geoms (type, size, pose, collision flags and
contact parameters), mirrored joints (anchor, axis, range, damping, ...) and matching
actuators. Under the reflection a rotation about axis ``a`` becomes a rotation about
``-M a``, so a paired hinge with world axis ``b = -M a`` has sign +1 and ``b = +M a``
sign -1 (a slide joint: ``b = +M a`` gives +1). From the pairing it derives the signed
permutation of the actuated joints in qpos order, the `SignedPerm` the env must use.

`free_joint_reps(mj_model)` derives, from the same reflection, the signed permutations
of a free root joint's qpos and qvel. `symmrl.envs.robots.base.Robot.load_model` runs
both when a robot's scene is first built and compares them with the robot's declared
representations.

The check is exact up to ``tol`` (metres for positions; relative for mass, inertia and
the other parameters), so a model that passes is symmetric in everything the physics
sees, and a policy mirrored with the derived rep sees a mirrored world.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from symmrl.symmetry import SignedPerm

M = np.diag([1.0, -1.0, 1.0])
_GEOM_PARAMS = ("geom_contype", "geom_conaffinity", "geom_condim", "geom_priority",
                "geom_friction", "geom_solref", "geom_solimp", "geom_margin", "geom_gap",
                "geom_solmix", "geom_group")
_JOINT_PARAMS = ("dof_damping", "dof_armature", "dof_frictionloss")
_ACT_PARAMS = ("actuator_gainprm", "actuator_biasprm", "actuator_gear", "actuator_forcerange",
               "actuator_ctrlrange", "actuator_gaintype", "actuator_biastype", "actuator_dyntype")


@dataclasses.dataclass(frozen=True)
class Issue:
    """One asymmetry: which element, which quantity, and by how much."""

    kind: str  # "body", "geom", "joint", "actuator"
    name: str  # element name (and its partner's, "a <-> b")
    quantity: str  # e.g. "mass", "com", "inertia", "axis"
    error: float  # max abs (or relative) deviation from the mirror image
    detail: str = ""

    def __str__(self) -> str:
        extra = f" ({self.detail})" if self.detail else ""
        return f"{self.kind} {self.name}: {self.quantity} off by {self.error:.3g}{extra}"


@dataclasses.dataclass(frozen=True)
class MirrorReport:
    """Result of `check_mirror`.

    Attributes:
      issues: every asymmetry found (empty iff the model is symmetric within tol).
      body_pairs: body name -> mirror partner's name (itself when on the plane).
      joint_pairs: joint name -> (partner name, sign) for hinge and slide joints.
      joint_rep: signed permutation over the actuated joints in qpos order, or None if
        some actuated joint has no mirror partner.
      joint_names: the actuated joints in qpos order (the rep's coordinates).
    """

    issues: tuple[Issue, ...]
    body_pairs: dict[str, str]
    joint_pairs: dict[str, tuple[str, int]]
    joint_rep: SignedPerm | None
    joint_names: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.issues

    def __str__(self) -> str:
        head = (f"mirror check: {'OK' if self.ok else f'{len(self.issues)} asymmetries'}; "
                f"{len(self.body_pairs)} bodies, {len(self.joint_pairs)} joints paired")
        lines = [head] + [f"  - {issue}" for issue in self.issues]
        if self.joint_rep is not None:
            lines.append(f"  joint rep over {list(self.joint_names)}:")
            lines.append(f"    perm={list(self.joint_rep.perm)} sign={list(self.joint_rep.sign)}")
        return "\n".join(lines)


def _name(m: mujoco.MjModel, objtype: mujoco.mjtObj, i: int) -> str:
    name = mujoco.mj_id2name(m, objtype, i)
    if name:
        return name
    if objtype == mujoco.mjtObj.mjOBJ_GEOM:  # unnamed geom: "<body>/geom<k>"
        body = int(m.geom_bodyid[i])
        k = int(np.sum(m.geom_bodyid[:i] == body))
        return f"{_name(m, mujoco.mjtObj.mjOBJ_BODY, body)}/geom{k}"
    return f"#{i}"


def _rel_err(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), np.max(np.abs(b)), 1e-12))


class _Checker:
    """Holds the model in the root frame and collects issues (internal)."""

    def __init__(self, m: mujoco.MjModel, tol: float):
        self.m, self.tol, self.issues = m, tol, []
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        free = np.flatnonzero(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
        self.root = int(m.jnt_bodyid[free[0]]) if len(free) else 1
        r, p0 = d.xmat[self.root].reshape(3, 3), d.xpos[self.root]
        self.pos = lambda x: (np.asarray(x) - p0) @ r  # world point -> root frame
        self.rot = lambda x: r.T @ np.asarray(x)  # world direction/frame -> root frame
        self.d = d

    def add(self, kind, name, quantity, error, detail=""):
        self.issues.append(Issue(kind, name, quantity, float(error), detail))

    # -- bodies
    def body_frame(self, b: int):
        d = self.d
        inertia_world = (d.ximat[b].reshape(3, 3) @ np.diag(self.m.body_inertia[b])
                         @ d.ximat[b].reshape(3, 3).T)
        return (self.pos(d.xpos[b]), self.pos(d.xipos[b]), self.rot(inertia_world))

    def subtree(self) -> list[int]:
        m = self.m
        inside = {self.root}
        for b in range(self.root + 1, m.nbody):  # parents precede children
            if m.body_parentid[b] in inside:
                inside.add(b)
        return sorted(inside)

    def pair_bodies(self) -> dict[int, int]:
        """Pair children of paired parents, greedily by mirrored position + COM distance.

        Pairing is by geometry, not names, so a wrongly placed body is still paired with
        its nearest mirror candidate and its deviation is reported as an issue.
        """
        m, pairs = self.m, {self.root: self.root}
        children = {b: [] for b in range(m.nbody)}
        for b in self.subtree()[1:]:
            children[int(m.body_parentid[b])].append(b)
        stack = [self.root]
        while stack:
            a = stack.pop()
            b = pairs[a]
            frames = {c: self.body_frame(c) for c in children[a] + children[b]}
            costs = sorted(
                (np.linalg.norm(frames[cb][0] - M @ frames[ca][0])
                 + np.linalg.norm(frames[cb][1] - M @ frames[ca][1]), ca, cb)
                for ca in children[a] for cb in children[b])
            for _, ca, cb in costs:
                if ca not in pairs and cb not in pairs:
                    pairs[ca], pairs[cb] = cb, ca
                    stack.append(min(ca, cb))
            for c in dict.fromkeys(children[a] + children[b]):
                if c not in pairs:
                    self.add("body", _name(m, mujoco.mjtObj.mjOBJ_BODY, c), "partner", np.inf,
                             "no unpaired child of the mirror parent")
        return pairs

    def check_body(self, a: int, b: int):
        m, tol = self.m, self.tol
        label = f"{_name(m, mujoco.mjtObj.mjOBJ_BODY, a)} <-> {_name(m, mujoco.mjtObj.mjOBJ_BODY, b)}"
        (pa, ca, ia), (pb, cb, ib) = self.body_frame(a), self.body_frame(b)
        unit = "m, = 2 x distance from the plane" if a == b else "m"
        for quantity, err in (("position", np.max(np.abs(pb - M @ pa))),
                              ("com", np.max(np.abs(cb - M @ ca)))):
            if err > tol:
                self.add("body", label, quantity, err, unit)
        if (e := _rel_err(m.body_mass[a], m.body_mass[b])) > tol:
            self.add("body", label, "mass", e, f"{m.body_mass[a]:.6g} vs {m.body_mass[b]:.6g} kg")
        if (e := _rel_err(ib, M @ ia @ M)) > tol:
            self.add("body", label, "inertia", e, "relative, I' = M I M in the root frame")
        self.check_geoms(a, b, label)
        self.check_joints(a, b, label)

    # -- geoms
    def geom_shape(self, g: int):
        """Root-frame centre and shape tensor R diag(size^2) R^T (invariant to axis flips)."""
        m, d = self.m, self.d
        size = np.array(m.geom_size[g], float)
        t = m.geom_type[g]
        if t in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
            size = np.array([size[0], size[0], size[1]])
        elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
            size = np.full(3, size[0])
        r = self.rot(d.geom_xmat[g].reshape(3, 3))
        return self.pos(d.geom_xpos[g]), r @ np.diag(size**2) @ r.T

    def check_geoms(self, a: int, b: int, label: str):
        m = self.m
        ga = np.flatnonzero(m.geom_bodyid == a)
        gb = list(np.flatnonzero(m.geom_bodyid == b))
        for g in ga:
            pa, sa = self.geom_shape(g)
            cand = [(np.max(np.abs(self.geom_shape(h)[0] - M @ pa))
                     + np.max(np.abs(self.geom_shape(h)[1] - M @ sa @ M)), h)
                    for h in gb if m.geom_type[h] == m.geom_type[g]]
            gname = _name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
            if not cand:
                self.add("geom", f"{gname} (body {label})", "partner", np.inf, "no geom of same type")
                continue
            err, h = min(cand)
            gb.remove(h)
            glabel = f"{gname} <-> {_name(m, mujoco.mjtObj.mjOBJ_GEOM, h)}"
            if err > self.tol:
                self.add("geom", glabel, "pose/size", err, "m or m^2")
            for f in _GEOM_PARAMS:
                if (e := _rel_err(getattr(m, f)[g], getattr(m, f)[h])) > self.tol:
                    self.add("geom", glabel, f.removeprefix("geom_"), e)
        for h in gb:
            self.add("geom", f"{_name(m, mujoco.mjtObj.mjOBJ_GEOM, h)} (body {label})",
                     "partner", np.inf, "unmatched geom")

    # -- joints
    def check_joints(self, a: int, b: int, label: str):
        m, d = self.m, self.d
        ja = [j for j in np.flatnonzero(m.jnt_bodyid == a) if m.jnt_type[j] >= 2]
        jb = [j for j in np.flatnonzero(m.jnt_bodyid == b) if m.jnt_type[j] >= 2]
        if len(ja) != len(jb):
            self.add("joint", f"body {label}", "count", abs(len(ja) - len(jb)))
            return
        for j, k in zip(ja, jb):
            jl = f"{_name(m, mujoco.mjtObj.mjOBJ_JOINT, j)} <-> {_name(m, mujoco.mjtObj.mjOBJ_JOINT, k)}"
            if (e := np.max(np.abs(self.pos(d.xanchor[k]) - M @ self.pos(d.xanchor[j])))) > self.tol:
                self.add("joint", jl, "anchor", e, "m")
            ax_a, ax_b = self.rot(d.xaxis[j]), self.rot(d.xaxis[k])
            hinge = m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
            plus = -M @ ax_a if hinge else M @ ax_a  # partner axis giving sign +1
            err_p, err_m = np.max(np.abs(ax_b - plus)), np.max(np.abs(ax_b + plus))
            sign = 1 if err_p <= err_m else -1
            if min(err_p, err_m) > self.tol or m.jnt_type[j] != m.jnt_type[k]:
                self.add("joint", jl, "axis", min(err_p, err_m), "neither -M a nor +M a")
            self.joint_pairs[j], self.joint_pairs[k] = (k, sign), (j, sign)
            lo, hi = m.jnt_range[j]
            want = (lo, hi) if sign == 1 else (-hi, -lo)
            if m.jnt_limited[j] != m.jnt_limited[k] or (
                    m.jnt_limited[j] and (e := _rel_err(m.jnt_range[k], want)) > self.tol):
                self.add("joint", jl, "range", e if m.jnt_limited[j] else np.inf,
                         f"{m.jnt_range[k]} vs mirrored {np.array(want)}")
            da, db = m.jnt_dofadr[j], m.jnt_dofadr[k]
            for f in _JOINT_PARAMS:
                if (e := _rel_err(getattr(m, f)[da], getattr(m, f)[db])) > self.tol:
                    self.add("joint", jl, f.removeprefix("dof_"), e)
            if (e := _rel_err(m.qpos0[m.jnt_qposadr[k]],
                              sign * m.qpos0[m.jnt_qposadr[j]])) > self.tol:
                self.add("joint", jl, "qpos0", e)

    def check_actuators(self):
        m = self.m
        by_joint = {int(m.actuator_trnid[i, 0]): i for i in range(m.nu)
                    if m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT}
        for j, i in by_joint.items():
            k = self.joint_pairs.get(j, (None,))[0]
            if k is None or k < j:
                continue
            al = f"{_name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i)}"
            if k not in by_joint:
                self.add("actuator", al, "partner", np.inf, "mirror joint is not actuated")
                continue
            i2 = by_joint[k]
            al += f" <-> {_name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i2)}"
            for f in _ACT_PARAMS:
                if (e := _rel_err(getattr(m, f)[i], getattr(m, f)[i2])) > self.tol:
                    self.add("actuator", al, f.removeprefix("actuator_"), e)


def check_mirror(mj_model: mujoco.MjModel, tol: float = 1e-6) -> MirrorReport:
    """Check sagittal mirror symmetry of ``mj_model`` and derive its joint rep.

    Args:
      mj_model: a compiled model; its root body (the one with the free joint, else
        body 1) defines the mirror plane (its x-z plane at ``qpos0``).
      tol: tolerance, metres for positions and axes, relative for mass, inertia and
        joint/geom/actuator parameters.

    Returns:
      A `MirrorReport`; ``report.joint_rep`` acts on the actuated joints in qpos order
      (``y_i = sign_i * x[perm_i]``).
    """
    c = _Checker(mj_model, tol)
    c.joint_pairs = {}
    pairs = c.pair_bodies()
    for a in sorted(pairs):
        if a <= pairs[a]:
            c.check_body(a, pairs[a])
    c.check_actuators()
    m = mj_model
    actuated = sorted({int(m.actuator_trnid[i, 0]) for i in range(m.nu)
                       if m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT},
                      key=lambda j: m.jnt_qposadr[j])
    index = {j: n for n, j in enumerate(actuated)}
    rep = None
    if all(j in c.joint_pairs and c.joint_pairs[j][0] in index for j in actuated):
        rep = SignedPerm([index[c.joint_pairs[j][0]] for j in actuated],
                         [c.joint_pairs[j][1] for j in actuated])
    name = lambda objtype, i: _name(m, objtype, i)
    return MirrorReport(
        issues=tuple(c.issues),
        body_pairs={name(mujoco.mjtObj.mjOBJ_BODY, a): name(mujoco.mjtObj.mjOBJ_BODY, b)
                    for a, b in sorted(pairs.items())},
        joint_pairs={name(mujoco.mjtObj.mjOBJ_JOINT, j): (name(mujoco.mjtObj.mjOBJ_JOINT, k), s)
                     for j, (k, s) in sorted(c.joint_pairs.items())},
        joint_rep=rep,
        joint_names=tuple(name(mujoco.mjtObj.mjOBJ_JOINT, j) for j in actuated),
    )


def free_joint_reps(mj_model: mujoco.MjModel) -> tuple[SignedPerm, SignedPerm] | None:
    """The mirror's action on a free root joint, derived from ``M``: ``(qpos [7], qvel [6])``.

    Position ``p → M p``; the orientation ``R → M R M``, i.e. the quaternion
    ``(w, v) → (w, −M v)``; the linear velocity ``v → M v`` and the angular velocity (an
    axial vector, body frame) ``ω → −M ω``. None if joint 0 is not a free joint at
    ``qpos[0:7]``, ``qvel[0:6]``.
    """
    m = mj_model
    if not (m.njnt and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
            and m.jnt_qposadr[0] == 0 and m.jnt_dofadr[0] == 0):
        return None
    quat = np.diag(np.concatenate([[1.0], -np.diag(M)]))
    block = lambda *ms: np.block([[a if i == j else np.zeros((len(a), len(b)))
                                   for j, b in enumerate(ms)] for i, a in enumerate(ms)])
    return (SignedPerm.from_matrix(block(M, quat)), SignedPerm.from_matrix(block(M, -M)))

