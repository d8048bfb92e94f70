"""The PNG of `symmrl.view --plot`: the task's series against time, and a top view.

Left, one panel per series of `traces` (the task's ``trace(qpos)``, e.g. door's hinge
angle and base x; without one, the base height), env and twin as lines (door: the
right-door and left-door sides), with the task's thresholds (`marks`, the task's
``trace_marks()``: door's success rule) as grey lines. Right, the top view: the
xy paths of the base and of what the task's ``paths(qpos)`` names (dribble: the ball),
the env's solid and the twin's mirrored back (y → −y) dashed, so that for a mirrored
rollout the two overlay (the twin's own path dotted, faint) (until the first episode end: resets are not mirrored), each
episode a line of its own.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from symmrl.view_scene import Recording, root_qpos

__all__ = ["TIME", "marks", "paths", "traces", "write_plot"]

MIRROR_XY = np.array([1.0, -1.0])
"""The sagittal mirror (y → −y) on xy points."""


def traces(pure: Any, rec: Recording) -> dict[str, np.ndarray]:
    """``{name: [T, E]}``: the task's ``trace(qpos)`` series, else the base height."""
    if hasattr(pure, "trace"):
        return {k: np.asarray(v) for k, v in pure.trace(rec.qpos).items()}
    return {"base height, m": rec.qpos[..., 2]}


TIME = "time, s"
"""The key of `marks` whose values are times (vertical lines on every panel)."""


def marks(pure: Any) -> dict[str, tuple[tuple[float, str], ...]]:
    """``{series name: ((value, label), ...)}``: the task's ``trace_marks()`` (door: the
    success thresholds; `TIME`: times), else ``{}``."""
    if not hasattr(pure, "trace_marks"):
        return {}
    return {k: tuple((float(v), str(label)) for v, label in lines)
            for k, lines in pure.trace_marks().items()}


def paths(pure: Any, rec: Recording) -> dict[str, np.ndarray]:
    """``{name: [T, E, 2]}`` world xy paths: the base (a free first joint) and the task's
    ``paths(qpos)`` (e.g. dribble's ball); empty if there are none."""
    out = {}
    root = root_qpos(pure.mj_model)
    if root is not None:
        out["base"] = rec.qpos[..., root][..., :2]
    if hasattr(pure, "paths"):
        out.update({k: np.asarray(v) for k, v in pure.paths(rec.qpos).items()})
    return out


def write_plot(pure: Any, rec: Recording, path: str, labels=None) -> None:
    """Writes the PNG of the module docstring (needs the ``plot`` extra); ``labels``:
    the envs' names in the legends (default: the recording's, `Recording.names`)."""
    from symmrl._extras import require

    matplotlib = require("matplotlib", "plot")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = rec.names if labels is None else labels
    series, xy, lines = traces(pure, rec), paths(pure, rec), marks(pure)
    t = np.arange(rec.qpos.shape[0]) * rec.dt
    n = len(series)
    fig = plt.figure(figsize=(12 if xy else 7, max(2.6 * n, 4.8 if xy else 0)))
    grid = fig.add_gridspec(n, 2 if xy else 1, width_ratios=[1, 1] if xy else [1])
    axes = [fig.add_subplot(grid[i, 0]) for i in range(n)]
    for ax, (name, v) in zip(axes, series.items()):
        for e in range(v.shape[1]):
            ax.plot(t, v[:, e], label=labels[e], lw=1.5, ls="-" if e == 0 else "--")
        _draw_marks(ax, lines.get(name, ()), lines.get(TIME, ()), label_times=ax is axes[0])
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    for ax in axes[1:]:
        ax.sharex(axes[0])
    axes[0].legend()
    axes[-1].set_xlabel("time, s")
    if xy:
        _top_view(fig.add_subplot(grid[:, 1]), xy, rec.done, labels)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _draw_marks(ax, values, times, label_times: bool) -> None:
    """Grey lines with their labels: horizontal at ``values``, vertical at ``times``."""
    import matplotlib.transforms as mtransforms

    style = dict(c="0.4", lw=0.9, zorder=1)
    for v, label in values:
        ax.axhline(v, ls=":", **style)
        ax.text(0.01, v, label, transform=mtransforms.blended_transform_factory(
            ax.transAxes, ax.transData), va="bottom", fontsize=7, color="0.3")
    for t, label in times:
        ax.axvline(t, ls="-.", **style)
        if label_times:
            ax.text(t, 0.03, f"{label} ", transform=mtransforms.blended_transform_factory(
                ax.transData, ax.transAxes), ha="right", va="bottom", fontsize=7, color="0.3")
    if values:
        ax.margins(y=0.12)  # room for the top line's label


def _episodes(p: np.ndarray, done: np.ndarray) -> list[np.ndarray]:
    """``p [T, 2]`` split into episodes: a step with ``done`` already shows the reset."""
    return np.split(p, np.flatnonzero(done > 0))


def _top_view(ax, xy: dict[str, np.ndarray], done: np.ndarray, labels) -> None:
    for i, (name, p) in enumerate(xy.items()):
        c = f"C{i % 10}"
        lines = [(0, 1.0, dict(lw=1.8, ls="-"), f"{name}, {labels[0]}")]
        if p.shape[1] > 1:
            lines += [(1, MIRROR_XY, dict(lw=1.2, ls="--"),
                       f"{name}, {labels[1]} mirrored back (y → −y)"),
                      (1, 1.0, dict(lw=0.8, ls=":", alpha=0.5), f"{name}, {labels[1]}")]
        for e, flip, style, label in lines:
            for k, seg in enumerate(_episodes(p[:, e] * flip, done[:, e])):
                if len(seg):
                    ax.plot(seg[:, 0], seg[:, 1], c=c, label=None if k else label, **style)
                    ax.plot(*seg[0], "o", c=c, ms=4, alpha=style.get("alpha", 1.0))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x, m")
    ax.set_ylabel("y, m")
    ax.set_title("top view (o: an episode's start)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
