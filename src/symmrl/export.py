"""``python -m symmrl.export --run RUN_DIR``: a trained policy as ONNX and as plain NumPy.

The exported function is the deterministic policy, the action mean of
`symmrl.eval.make_policy`::

    obs → (obs − mean) / std → clip to ±obs_clip → x → dense MLP → action mean

With an adaptation module (``adaptation_hidden`` in ``policy.yaml``, the dribble actor:
`symmrl.nets.MLPPolicy`), a second dense MLP reads ``x`` and the mean network reads
``concat(x, latent)``::

    x → adaptation MLP → latent;  concat(x, latent) → dense MLP → action mean

The normaliser and its clip are left out where the run trained without one
(``normalize_obs: false`` in ``policy/policy.yaml``). An ``eqic`` actor is exported as the
dense MLP with the same outputs (``ActorCritic.export_dense``, src/symmrl/nets/factory.py;
`symmrl.ppo.checkpoint.save_policy` already stores it as ``dense_actor``), so the files
hold plain layers whatever the variant. The action std and the task's own action
processing (clipping, scaling to joint targets) are not part of the export. ``obs`` is
the actor observation as the task's vector env returns it, history frames included
(e.g. stand_turn's stacked frames), so the caller keeps the history.

Files, in ``RUN_DIR/export/`` (``RUN_DIR/export/seed_K/`` for a run with several seeds;
``--out DIR`` writes elsewhere):

* ``policy.onnx``: ONNX opset 17 (IR version 8), input ``obs [batch, obs_size]`` float32,
  output ``action [batch, action_size]``; built with the ``onnx`` package alone
  (``onnx.helper``: Sub, Div, Clip, MatMul, Add, Concat and the activation's ops). The graph's
  metadata names the task, variant and seed.
* ``policy.npz``: ``kernel_i [in, out]`` and ``bias_i [out]`` for ``i < num_layers``,
  ``activation`` (a name), and, with a normaliser, ``obs_mean``, ``obs_std`` (already
  ``sqrt(max(var, 1e-8))``) and ``obs_clip``; with an adaptation module also
  ``adapt_kernel_i``, ``adapt_bias_i`` for ``i < adapt_num_layers`` (the same activation
  after every layer but its last). `run_numpy` runs it with NumPy alone.

`run_numpy`, `load_npz` and `NUMPY_ACTIVATIONS` need nothing but NumPy, and importing
this module imports nothing else, so they can run on a robot without JAX; the export
itself needs JAX and ``onnx`` (``pip install symmrl[export]``; the tests also need
``onnxruntime``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = ["NUMPY_ACTIVATIONS", "ExportedPolicy", "export_run", "exported_policy",
           "load_npz", "run_numpy", "save_npz", "to_onnx"]

OPSET = 17
"""ONNX opset of `to_onnx` (no op newer than opset 13 is used)."""
IR_VERSION = 8
"""ONNX IR version written (the one of opset 17), so older runtimes load the file too."""
VAR_FLOOR = 1e-8
"""The variance floor of `symmrl.normalize.normalize`."""
INSTALL_HINT = "pip install symmrl[export]"


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # no overflow for large |x|


def _gelu_tanh(x: np.ndarray) -> np.ndarray:
    """``jax.nn.gelu``'s default (approximate=True), the tanh approximation."""
    c = np.asarray(np.sqrt(2.0 / np.pi), x.dtype)
    return x * (0.5 * (1.0 + np.tanh(c * (x + np.asarray(0.044715, x.dtype) * x ** 3))))


NUMPY_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0))),
    "relu": lambda x: np.maximum(x, 0),
    "tanh": np.tanh,
    "silu": lambda x: x * _sigmoid(x),
    "gelu": _gelu_tanh,
    "softplus": lambda x: np.logaddexp(x, np.zeros((), x.dtype)),
    "identity": lambda x: x,
}
"""NumPy twins of `symmrl.nets.ACTIVATIONS` (the same names and formulas)."""


def run_numpy(weights: Mapping[str, Any], obs: Any) -> np.ndarray:
    """The exported policy's action mean, with NumPy only.

    Args:
      weights: the arrays of ``policy.npz`` (``np.load(path)`` or `load_npz`).
      obs: ``[..., obs_size]`` raw observations.

    Returns:
      ``[..., action_size]`` float32 action means.
    """
    x = np.asarray(obs, np.float32)
    if "obs_mean" in weights:
        clip = np.float32(weights["obs_clip"])
        x = np.clip((x - weights["obs_mean"]) / weights["obs_std"], -clip, clip)
    act = NUMPY_ACTIVATIONS[str(weights["activation"])]

    def mlp(x, prefix, n):
        for i in range(n):
            x = x @ weights[f"{prefix}kernel_{i}"] + weights[f"{prefix}bias_{i}"]
            if i < n - 1:
                x = act(x)
        return x

    if "adapt_num_layers" in weights:
        latent = mlp(x, "adapt_", int(weights["adapt_num_layers"]))
        x = np.concatenate([x, latent.astype(x.dtype, copy=False)], axis=-1)
    return mlp(x, "", int(weights["num_layers"])).astype(np.float32, copy=False)


def load_npz(path: str) -> dict[str, np.ndarray]:
    """The arrays of a ``policy.npz`` as a dict (NumPy only; no pickled objects)."""
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


# --------------------------------------------------------------------------- export


class ExportedPolicy:
    """The deterministic policy as plain float32 arrays.

    Attributes:
      kernels, biases: the dense layers, ``[in, out]`` and ``[out]``.
      activation: a name from `NUMPY_ACTIVATIONS` (after every layer but the last).
      obs_mean, obs_std, obs_clip: the normaliser (None where the run used none).
      meta: task, variant, seed and sizes, for the files' metadata.
      adapt_kernels, adapt_biases: the adaptation module's dense layers (empty without
        one); the first of ``kernels`` then reads ``concat(obs, latent)``.
    """

    def __init__(self, kernels, biases, activation, obs_mean, obs_std, obs_clip, meta,
                 adapt_kernels=(), adapt_biases=()):
        self.kernels = [np.asarray(k, np.float32) for k in kernels]
        self.biases = [np.asarray(b, np.float32) for b in biases]
        self.adapt_kernels = [np.asarray(k, np.float32) for k in adapt_kernels]
        self.adapt_biases = [np.asarray(b, np.float32) for b in adapt_biases]
        self.activation = str(activation)
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, np.float32)
        self.obs_std = None if obs_std is None else np.asarray(obs_std, np.float32)
        self.obs_clip = None if obs_clip is None else float(obs_clip)
        self.meta = dict(meta)
        if self.activation not in NUMPY_ACTIVATIONS:
            raise ValueError(f"cannot export activation {self.activation!r}; exportable: "
                             f"{', '.join(NUMPY_ACTIVATIONS)}")

    @property
    def obs_size(self) -> int:
        if self.adapt_kernels:
            return self.adapt_kernels[0].shape[0]
        return self.kernels[0].shape[0]

    @property
    def action_size(self) -> int:
        return self.kernels[-1].shape[1]

    def arrays(self) -> dict[str, np.ndarray]:
        """The ``policy.npz`` contents."""
        out: dict[str, np.ndarray] = {"num_layers": np.asarray(len(self.kernels)),
                                      "activation": np.asarray(self.activation)}
        for i, (k, b) in enumerate(zip(self.kernels, self.biases, strict=True)):
            out[f"kernel_{i}"], out[f"bias_{i}"] = k, b
        if self.adapt_kernels:
            out["adapt_num_layers"] = np.asarray(len(self.adapt_kernels))
            for i, (k, b) in enumerate(zip(self.adapt_kernels, self.adapt_biases, strict=True)):
                out[f"adapt_kernel_{i}"], out[f"adapt_bias_{i}"] = k, b
        if self.obs_mean is not None:
            out.update(obs_mean=self.obs_mean, obs_std=self.obs_std,
                       obs_clip=np.asarray(self.obs_clip, np.float32))
        out["meta"] = np.asarray(json.dumps(self.meta, sort_keys=True))
        return out


def _dense_actor_params(meta: dict, tree: Any) -> dict:
    """The dense actor's params of one seed's policy tree: ``mean`` (``dense_0 ..
    dense_L``) and, with an adaptation module, ``adaptation``."""
    if "dense_actor" in tree:
        return tree["dense_actor"]["params"]
    if meta["nets"] == "mlp":
        return tree["actor"]["params"]
    # An equivariant actor saved without its dense export: bake it here. The saved tree
    # has no critic, so zeros stand in (their export is discarded).
    import jax

    from symmrl.envs import make
    from symmrl.nets import make_actor_critic

    env = make(meta["task"], num_envs=1, **(meta.get("env") or {}))  # history stacked
    hidden = tuple(meta["actor_hidden"])
    ac = make_actor_critic(meta["nets"], env.symmetry, hidden, hidden, meta["activation"],
                           std_param=meta.get("std_param", "log"),
                           adaptation_hidden=tuple(meta.get("adaptation_hidden") or ()))
    shapes = jax.eval_shape(ac.init, jax.random.key(0))["critic"]  # traced, not run
    critic = jax.tree.map(lambda s: np.zeros(s.shape, s.dtype), shapes)
    actor = jax.tree.map(jax.numpy.asarray, tree["actor"])  # host arrays work too
    _, dense = ac.export_dense({"actor": actor, "critic": critic})
    return dense["actor"]["params"]


def _chain(layers: Mapping[str, Any], what: str) -> tuple[list, list]:
    """``(kernels, biases)`` of an `symmrl.nets.MLP`'s params ``dense_0 .. dense_L``."""
    names = [f"dense_{i}" for i in range(len(layers))]
    if sorted(layers) != sorted(names):
        raise ValueError(f"unexpected {what} layers {sorted(layers)}; expected {names}")
    return ([np.asarray(layers[k]["kernel"]) for k in names],
            [np.asarray(layers[k]["bias"]) for k in names])


def exported_policy(meta: dict, tree: Any, seed_index: int = 0) -> ExportedPolicy:
    """The plain arrays of seed ``seed_index`` of a saved policy (`symmrl.ppo.policy_io.load`).

    Raises:
      ValueError: a seed index out of range (naming the allowed ones), or an activation
        that cannot be exported.
    """
    from symmrl.ppo.policy_io import SavedPolicy

    seeds = int(meta.get("seeds", 1))
    if not 0 <= seed_index < seeds:
        raise ValueError(f"--seed-index {seed_index} out of range: the run has {seeds} "
                         f"seed(s); allowed: {', '.join(map(str, range(seeds)))}")
    tree = SavedPolicy(meta, tree).seed_params(seed_index)
    params = _dense_actor_params(meta, tree)
    kernels, biases = _chain(params["mean"], "actor")
    adapt_k, adapt_b = ([], []) if not meta.get("adaptation_hidden") else _chain(
        params["adaptation"], "adaptation module")
    if meta.get("normalize_obs", True):
        stats = tree["obs_stats"]
        var = np.asarray(stats["var"], np.float32)
        mean = np.asarray(stats["mean"], np.float32)
        std = np.sqrt(np.maximum(var, np.float32(VAR_FLOOR)))
        clip = float(meta["obs_clip"])
    else:
        mean = std = clip = None
    info = {"task": meta["task"], "variant": meta["variant"], "nets": meta["nets"],
            "seed_index": seed_index, "seeds": seeds, "seed": meta.get("seed")}
    return ExportedPolicy(kernels, biases, meta["activation"], mean, std, clip, info,
                          adapt_k, adapt_b)


def _import_onnx():
    try:
        import onnx
    except ImportError as e:
        raise ImportError(f"the ONNX export needs the onnx package ({INSTALL_HINT})") from e
    return onnx


def _activation_nodes(helper, name: str, x: str, out: str, i: int | str, consts: dict) -> list:
    """ONNX nodes computing ``out = activation(x)`` (the formulas of `NUMPY_ACTIVATIONS`)."""
    single = {"relu": "Relu", "tanh": "Tanh", "softplus": "Softplus", "identity": "Identity"}
    if name == "elu":
        return [helper.make_node("Elu", [x], [out], alpha=1.0)]
    if name in single:
        return [helper.make_node(single[name], [x], [out])]
    if name == "silu":
        return [helper.make_node("Sigmoid", [x], [f"sig_{i}"]),
                helper.make_node("Mul", [x, f"sig_{i}"], [out])]
    if name == "gelu":  # x * 0.5 * (1 + tanh(sqrt(2/pi) * (x + 0.044715 x^3)))
        for c, v in (("c_half", 0.5), ("c_one", 1.0), ("c_gelu_a", 0.044715),
                     ("c_gelu_s", float(np.sqrt(2.0 / np.pi)))):
            consts[c] = np.asarray(v, np.float32)
        t = lambda s: f"{s}_{i}"
        return [helper.make_node("Mul", [x, x], [t("x2")]),
                helper.make_node("Mul", [t("x2"), x], [t("x3")]),
                helper.make_node("Mul", ["c_gelu_a", t("x3")], [t("ax3")]),
                helper.make_node("Add", [x, t("ax3")], [t("inner")]),
                helper.make_node("Mul", ["c_gelu_s", t("inner")], [t("scaled")]),
                helper.make_node("Tanh", [t("scaled")], [t("th")]),
                helper.make_node("Add", ["c_one", t("th")], [t("onep")]),
                helper.make_node("Mul", ["c_half", t("onep")], [t("cdf")]),
                helper.make_node("Mul", [x, t("cdf")], [out])]
    raise ValueError(f"cannot export activation {name!r}")


def to_onnx(policy: ExportedPolicy):
    """The policy as an ``onnx.ModelProto`` (checked with ``onnx.checker``).

    Raises:
      ImportError: without the onnx package (with the install hint).
    """
    onnx = _import_onnx()
    from onnx import TensorProto, helper, numpy_helper

    consts: dict[str, np.ndarray] = {}
    nodes, x = [], "obs"
    if policy.obs_mean is not None:
        consts.update(obs_mean=policy.obs_mean, obs_std=policy.obs_std,
                      obs_clip_lo=np.asarray(-policy.obs_clip, np.float32),
                      obs_clip_hi=np.asarray(policy.obs_clip, np.float32))
        nodes += [helper.make_node("Sub", ["obs", "obs_mean"], ["obs_centred"]),
                  helper.make_node("Div", ["obs_centred", "obs_std"], ["obs_scaled"]),
                  helper.make_node("Clip", ["obs_scaled", "obs_clip_lo", "obs_clip_hi"],
                                   ["obs_normalized"])]
        x = "obs_normalized"

    def chain(x: str, kernels, biases, p: str, out: str) -> None:
        n = len(kernels)
        for i, (k, b) in enumerate(zip(kernels, biases, strict=True)):
            consts[f"{p}kernel_{i}"], consts[f"{p}bias_{i}"] = k, b
            last = i == n - 1
            pre = out if last else f"{p}pre_{i}"
            nodes.extend([helper.make_node("MatMul", [x, f"{p}kernel_{i}"], [f"{p}matmul_{i}"]),
                          helper.make_node("Add", [f"{p}matmul_{i}", f"{p}bias_{i}"], [pre])])
            if not last:
                nodes.extend(_activation_nodes(helper, policy.activation, pre,
                                               f"{p}hidden_{i}", f"{p}{i}", consts))
                x = f"{p}hidden_{i}"

    if policy.adapt_kernels:  # latent = adaptation(x); the mean reads concat(x, latent)
        chain(x, policy.adapt_kernels, policy.adapt_biases, "adapt_", "latent")
        nodes.append(helper.make_node("Concat", [x, "latent"], ["obs_latent"], axis=-1))
        x = "obs_latent"
    chain(x, policy.kernels, policy.biases, "", "action")
    graph = helper.make_graph(
        nodes, "symmrl_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", policy.obs_size])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT,
                                       ["batch", policy.action_size])],
        initializer=[numpy_helper.from_array(v, name=k) for k, v in consts.items()],
    )
    model = helper.make_model(graph, producer_name="symmrl",
                              opset_imports=[helper.make_opsetid("", OPSET)],
                              ir_version=IR_VERSION,
                              doc_string="symmrl deterministic policy: the action mean")
    for k, v in {**policy.meta, "activation": policy.activation}.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = str(k), str(v)
    onnx.checker.check_model(model)
    return model


def save_npz(policy: ExportedPolicy, path: str) -> None:
    """Writes ``policy.npz`` (see the module docstring)."""
    np.savez(path, **policy.arrays())


def _inside(path: str, root: str) -> bool:
    path, root = os.path.realpath(path), os.path.realpath(root)
    return os.path.commonpath([path, root]) == root


def export_run(run: str, *, seed_index: int = 0, out: str | None = None) -> dict[str, str]:
    """Exports seed ``seed_index`` of the run's final policy; returns the written paths.

    Without ``out`` the files go to ``RUN_DIR/export/`` (``RUN_DIR/export/seed_K/`` for a
    run with several seeds), which must resolve inside the run directory.

    Raises:
      ValueError: no trained policy in ``run``, a bad seed index, an export directory that
        resolves outside the run (a symlink), or an activation that cannot be exported.
      ImportError: without the onnx package.
    """
    from symmrl.ppo.policy_io import load

    _import_onnx()  # fail before writing anything
    if not os.path.isdir(run):
        raise ValueError(f"no run directory {run!r}; --run takes a directory written by "
                         "python -m symmrl.train (it holds policy/policy.yaml)")
    try:
        saved = load(run)
        meta, tree = saved.meta, saved.tree
    except ValueError as e:
        raise ValueError(f"{e}; --run takes a directory written by python -m symmrl.train"
                         ) from None
    policy = exported_policy(meta, tree, seed_index)
    if out is None:
        out = os.path.join(run, "export")
        if int(meta.get("seeds", 1)) > 1:
            out = os.path.join(out, f"seed_{seed_index}")
        if not _inside(out, run):
            raise ValueError(f"{out} resolves to {os.path.realpath(out)}, outside the run "
                             f"directory; pass --out DIR to write there")
    import onnx

    model = to_onnx(policy)
    os.makedirs(out, exist_ok=True)
    paths = {"onnx": os.path.join(out, "policy.onnx"), "npz": os.path.join(out, "policy.npz")}
    onnx.save(model, paths["onnx"])
    save_npz(policy, paths["npz"])
    return paths


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):
        print(f"error: {message} (see python -m symmrl.export --help)", file=sys.stderr)
        raise SystemExit(2)


def main(argv: list[str] | None = None) -> int:
    p = _Parser(prog="python -m symmrl.export",
                description="Export a trained policy as policy.onnx and policy.npz.")
    p.add_argument("--run", required=True, help="run directory (holds policy/policy.yaml)")
    p.add_argument("--seed-index", type=int, default=0,
                   help="which seed of a multi-seed run (0 .. seeds-1; default 0)")
    p.add_argument("--out", default=None,
                   help="output directory (default: RUN_DIR/export, RUN_DIR/export/seed_K "
                        "for several seeds)")
    try:
        args = p.parse_args(argv)
        paths = export_run(args.run, seed_index=args.seed_index, out=args.out)
    except SystemExit as e:
        return int(e.code or 0)
    except (ValueError, KeyError, ImportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for path in paths.values():
        print(f"saved {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
