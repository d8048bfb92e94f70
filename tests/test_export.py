"""``python -m symmrl.export``: ONNX Runtime and the NumPy runner against symmrl's policy.

One tiny probe run per variant (module fixture): eqic with 2 seeds (policy tree with a
leading seed axis and a saved ``dense_actor``), ppo with 1 seed; and dribble actors with
an adaptation module, built and saved-as-a-tree without training.
"""

import functools
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from symmrl import export as ex  # noqa: E402
from symmrl import train  # noqa: E402
from symmrl.envs import make  # noqa: E402
from symmrl.ppo import policy_io  # noqa: E402

# its module fixtures (compiled steps, trained runs) are built once, on one xdist worker
pytestmark = pytest.mark.xdist_group("export_runs")

PROBE = os.path.join(os.path.dirname(__file__), "..", "configs", "probe.yaml")
TINY = ["--num-envs", "8", "--num-steps", "4", "--num-minibatches", "2", "--num-epochs", "1",
        "--actor-hidden", "8", "6", "--critic-hidden", "8", "--no-progress",
        "--updates-per-call", "2", "--total-steps", "64", "--compile-cache", ""]
TOL = 1e-5


def _err(a, ref):
    """The largest error, relative where ``|ref| > 1`` (actions reach ~20 at the obs clip,
    where float32 spacing is 2e-6), absolute below."""
    ref = np.asarray(ref)
    return float(np.max(np.abs(np.asarray(a) - ref) / np.maximum(1.0, np.abs(ref))))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """``{variant: run_dir}``: two updates of the probe task per variant."""
    out = tmp_path_factory.mktemp("export_runs")
    dirs = {}
    for variant, seeds in (("eqic", 2), ("ppo", 1)):
        argv = ["--config", PROBE, "--variant", variant, "--seeds", str(seeds), "--out",
                str(out), "--name", variant, *TINY]
        assert train.main(argv) == 0
        dirs[variant] = str(out / variant)
    return dirs


def _obs(n=256, size=6, seed=0):
    """Observations at several scales: the largest hit the normaliser's clip."""
    rng = np.random.default_rng(seed)
    scale = np.repeat([0.3, 1.0, 3.0, 100.0], n // 4)[:, None]
    return (rng.normal(size=(n, size)) * scale).astype(np.float32)


@functools.cache
def _symmrl_policy(run):
    """``(saved policy, jitted apply)`` of a run, as `symmrl.eval` loads and builds them."""
    import jax

    saved = policy_io.load(run)
    env = make(saved.task, **saved.env_overrides)
    return saved, jax.jit(saved.apply_fn(env.symmetry))


def _symmrl_mean(run, seed_index, obs):
    saved, policy = _symmrl_policy(run)
    return np.asarray(policy(saved.seed_params(seed_index), obs)[0])


def _session(path):
    return ort.InferenceSession(path, providers=["CPUExecutionProvider"])


@pytest.mark.parametrize("variant, seed_index, sub", [
    ("eqic", 0, "seed_0"), ("eqic", 1, "seed_1"), ("ppo", 0, "")])
def test_onnx_and_numpy_agree_with_symmrl_policy(runs, variant, seed_index, sub, capsys):
    run = runs[variant]
    assert ex.main(["--run", run, "--seed-index", str(seed_index)]) == 0
    out = os.path.join(run, "export", sub)
    assert f"saved {os.path.join(out, 'policy.onnx')}" in capsys.readouterr().out
    obs = _obs()
    ref = _symmrl_mean(run, seed_index, obs)
    onnx_out = _session(os.path.join(out, "policy.onnx")).run(["action"], {"obs": obs})[0]
    weights = ex.load_npz(os.path.join(out, "policy.npz"))
    np_out = ex.run_numpy(weights, obs)
    assert onnx_out.shape == np_out.shape == ref.shape == (len(obs), 2)
    assert _err(onnx_out, ref) < TOL
    assert _err(np_out, ref) < TOL
    assert np.max(np.abs(ref[: len(obs) // 4])) > 1e-2  # not a trivially zero policy
    # the normaliser is in the export: the trained statistics moved off (0, 1)
    assert "obs_mean" in weights and np.max(np.abs(weights["obs_mean"])) > 1e-3
    assert float(weights["obs_clip"]) == 10.0


def test_seeds_differ(runs):
    """The seed index picks that seed's weights (else the test above could pass twice)."""
    obs = _obs(64)
    a, b = (_symmrl_mean(runs["eqic"], s, obs) for s in (0, 1))
    assert np.max(np.abs(a - b)) > 1e-3


def test_exported_eqic_is_equivariant(runs):
    run = runs["eqic"]
    assert ex.main(["--run", run, "--seed-index", "0"]) == 0
    sess = _session(os.path.join(run, "export", "seed_0", "policy.onnx"))
    sym = make("probe").symmetry
    obs = _obs(seed=1)
    act = sess.run(["action"], {"obs": obs})[0]
    act_m = sess.run(["action"], {"obs": np.asarray(sym.obs(obs))})[0]
    err = _err(act_m, sym.action(act))
    assert err < TOL, err
    assert np.max(np.abs(act_m - act)) > 1e-2  # the mirror is not trivial here


def test_ppo_export_is_not_equivariant(runs):
    """The equivariance check can fail: an MLP policy is not equivariant."""
    run = runs["ppo"]
    assert ex.main(["--run", run]) == 0
    sess = _session(os.path.join(run, "export", "policy.onnx"))
    sym = make("probe").symmetry
    obs = _obs(seed=1)
    act = sess.run(["action"], {"obs": obs})[0]
    act_m = sess.run(["action"], {"obs": np.asarray(sym.obs(obs))})[0]
    assert np.max(np.abs(act_m - np.asarray(sym.action(act)))) > 1e-3


def test_dense_export_when_not_saved(runs):
    """An eqic tree without ``dense_actor`` is baked with ActorCritic.export_dense."""
    loaded = policy_io.load(runs["eqic"])
    meta, tree = loaded.meta, loaded.tree
    saved = ex.exported_policy(meta, tree, 1)
    baked = ex.exported_policy(meta, {k: v for k, v in tree.items() if k != "dense_actor"}, 1)
    for a, b in zip(saved.kernels + saved.biases, baked.kernels + baked.biases, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)


def test_every_activation_and_no_normaliser():
    """Each exportable activation, with and without a normaliser, against symmrl's nets."""
    import jax
    import jax.numpy as jnp

    from symmrl.nets import ACTIVATIONS, MLP
    from symmrl.normalize import RunningStats, normalize

    assert set(ex.NUMPY_ACTIVATIONS) == set(ACTIVATIONS)
    rng = np.random.default_rng(3)
    obs = _obs(64, 5, seed=3)
    mean = rng.normal(size=5).astype(np.float32)
    var = rng.uniform(0.1, 4.0, size=5).astype(np.float32)
    var[0] = 0.0  # a constant coordinate: the variance floor
    stats = RunningStats(mean=jnp.asarray(mean), var=jnp.asarray(var), count=jnp.asarray(10.0))
    std = np.sqrt(np.maximum(var, np.float32(ex.VAR_FLOOR)))
    widths = (5, 7, 4, 3)
    ks = [(rng.normal(size=(a, b)) / np.sqrt(a)).astype(np.float32)
          for a, b in zip(widths[:-1], widths[1:])]
    bs = [rng.normal(size=b).astype(np.float32) for b in widths[1:]]
    params = {"params": {f"dense_{i}": {"kernel": k, "bias": b}
                         for i, (k, b) in enumerate(zip(ks, bs))}}
    for name in ACTIVATIONS:
        mlp = MLP(widths[1:-1], widths[-1], name)
        for normalised in (True, False):
            if normalised:
                x = obs
                ref = jax.jit(lambda p, x, m=mlp: m.apply(p, normalize(stats, x, 10.0)))
                pol = ex.ExportedPolicy(ks, bs, name, mean, std, 10.0, {"task": "t"})
            else:  # without the clip, the 100x inputs would only test float32 rounding
                x = obs[: 3 * len(obs) // 4]
                ref = jax.jit(mlp.apply)
                pol = ex.ExportedPolicy(ks, bs, name, None, None, None, {"task": "t"})
            ref = np.asarray(ref(params, x))
            sess = ort.InferenceSession(ex.to_onnx(pol).SerializeToString(),
                                        providers=["CPUExecutionProvider"])
            onnx_out = sess.run(["action"], {"obs": x})[0]
            np_out = ex.run_numpy(pol.arrays(), x)
            where = f"{name}, normaliser {normalised}"
            assert _err(onnx_out, ref) < TOL, where
            assert _err(np_out, ref) < TOL, where


@pytest.fixture(scope="module")
def adapted():
    """A dribble actor with an adaptation module (2 frames, small widths), as `policy_io`
    saves it: ``(symmetry, {nets: (meta, tree)})``, eqic with its ``dense_actor``."""
    import jax

    from symmrl.nets import make_actor_critic

    env_kw = {"history_length": 2}
    sym = make("dribble", num_envs=1, **env_kw).symmetry  # the stacked frames
    size = sym.obs.size
    rng = np.random.default_rng(5)
    # mirror-invariant statistics, as eqic keeps them: (m + g m) / 2, (v + |g| v) / 2
    m = rng.normal(size=size).astype(np.float32)
    v = rng.uniform(0.2, 3.0, size=size).astype(np.float32)
    stats = {"mean": (m + np.asarray(sym.obs(m))) / 2,
             "var": (v + np.abs(np.asarray(sym.obs(v)))) / 2, "count": np.float32(10.0)}
    out = {}
    for nets, variant in (("equivariant", "eqic"), ("mlp", "ppo")):
        ac = make_actor_critic(nets, sym, (16, 8), (16,), adaptation_hidden=(8,))
        params = jax.device_get(ac.init(jax.random.PRNGKey(7)))
        tree = {"obs_stats": stats, "actor": params["actor"]}
        if nets != "mlp":
            tree["dense_actor"] = jax.device_get(ac.export_dense(params)[1]["actor"])
        meta = {"task": "dribble", "variant": variant, "nets": nets, "seeds": 1, "seed": 0,
                "actor_hidden": [16, 8], "adaptation_hidden": [8], "activation": "elu",
                "obs_clip": 10.0, "normalize_obs": True, "std_param": "log", "env": env_kw}
        out[variant] = (meta, tree)
    return sym, out


@pytest.mark.parametrize("variant", ["eqic", "ppo"])
def test_an_actor_with_an_adaptation_module_exports(adapted, variant):
    """ONNX and NumPy run the module and the mean network on concat(x, latent) as symmrl
    does; the eqic export is equivariant; its baked export (no dense_actor) matches."""
    sym, policies = adapted
    meta, tree = policies[variant]
    obs = _obs(64, sym.obs.size, seed=4)
    import jax

    ref = np.asarray(jax.jit(policy_io.SavedPolicy(meta, tree).apply_fn(sym))(tree, obs)[0])
    pol = ex.exported_policy(meta, tree)
    assert len(pol.adapt_kernels) == 2 and pol.obs_size == sym.obs.size == 2 * 78
    assert pol.kernels[0].shape[0] == sym.obs.size + sym.adaptation.size
    sess = ort.InferenceSession(ex.to_onnx(pol).SerializeToString(),
                                providers=["CPUExecutionProvider"])
    onnx_out = sess.run(["action"], {"obs": obs})[0]
    np_out = ex.run_numpy(pol.arrays(), obs)
    assert onnx_out.shape == np_out.shape == ref.shape == (64, sym.action.size)
    assert _err(onnx_out, ref) < TOL and _err(np_out, ref) < TOL
    # the module matters: the output changes when its last layer is zeroed
    cut = pol.arrays()
    cut["adapt_kernel_1"] = np.zeros_like(cut["adapt_kernel_1"])
    cut["adapt_bias_1"] = np.zeros_like(cut["adapt_bias_1"])
    assert np.max(np.abs(ex.run_numpy(cut, obs) - np_out)) > 1e-3
    mirrored = sess.run(["action"], {"obs": np.asarray(sym.obs(obs), np.float32)})[0]
    err = _err(mirrored, np.asarray(sym.action(onnx_out)))
    if variant == "eqic":
        assert err < TOL, err
        baked = ex.exported_policy(meta, {k: v for k, v in tree.items() if k != "dense_actor"})
        for a, b in zip(pol.adapt_kernels + pol.kernels, baked.adapt_kernels + baked.kernels,
                        strict=True):
            np.testing.assert_allclose(a, b, atol=1e-6)
    else:
        assert err > 1e-3  # the check can fail


@pytest.mark.parametrize("argv, message", [
    (["--run", "{tmp}/nope"], "no run directory"),
    (["--run", "{tmp}"], "no trained policy in"),
    (["--run", "{eqic}", "--seed-index", "2"], "allowed: 0, 1"),
    (["--run", "{ppo}", "--seed-index", "-1"], "allowed: 0"),
    (["--run", "{ppo}", "--seed-index", "one"], "invalid int value: 'one'"),
    ([], "the following arguments are required: --run"),
])
def test_bad_input_is_one_line_and_exit_2(runs, tmp_path, argv, message, capsys):
    argv = [a.format(tmp=tmp_path, **runs) for a in argv]
    assert ex.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err, err


def test_default_output_must_stay_inside_the_run(runs, tmp_path, capsys):
    run = runs["ppo"]
    link = os.path.join(run, "export")
    if os.path.isdir(link) and not os.path.islink(link):
        import shutil
        shutil.rmtree(link)
    os.symlink(tmp_path, link)
    try:
        assert ex.main(["--run", run]) == 2
        assert "outside the run directory; pass --out DIR" in capsys.readouterr().err
        assert not os.listdir(tmp_path)
        assert ex.main(["--run", run, "--out", str(tmp_path / "x")]) == 0
        assert sorted(os.listdir(tmp_path / "x")) == ["policy.npz", "policy.onnx"]
    finally:
        os.unlink(link)


def test_missing_onnx_names_the_extra(runs, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "onnx", None)  # import onnx raises ImportError
    assert ex.main(["--run", runs["ppo"], "--out", "/nonexistent/never"]) == 2
    assert "pip install symmrl[export]" in capsys.readouterr().err


def test_numpy_runner_needs_only_numpy(runs, tmp_path):
    """symmrl.export imports no JAX, flax or onnx: the runner works on a NumPy-only host."""
    run = runs["ppo"]
    assert ex.main(["--run", run, "--out", str(tmp_path)]) == 0
    obs = _obs(16)
    np.save(tmp_path / "obs.npy", obs)
    code = textwrap.dedent(f"""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("jax", "jaxlib", "flax", "onnx", "onnxruntime",
                                          "optax", "mujoco", "brax", "yaml", "orbax"):
                    raise ImportError("blocked: " + name)
        sys.meta_path.insert(0, Block())
        import numpy as np
        from symmrl.export import load_npz, run_numpy
        w = load_npz({str(tmp_path / "policy.npz")!r})
        np.save({str(tmp_path / "act.npy")!r}, run_numpy(w, np.load({str(tmp_path / "obs.npy")!r})))
    """)
    src = os.path.join(os.path.dirname(__file__), "..", "src")
    env = {**os.environ, "PYTHONPATH": os.path.abspath(src)}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=60)
    act = np.load(tmp_path / "act.npy")
    assert _err(act, _symmrl_mean(run, 0, obs)) < TOL
