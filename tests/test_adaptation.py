"""The actor's adaptation module (`PPOConfig.adaptation_hidden`, the reference's dribbling
actor): exact equivariance in eqic, gradients into the module, the parameter counts of
the designed sizes, the checks; slow: a dribble train + eval run with it."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import symmrl.envs as E
from symmrl.envs import dribble_obs as dro
from symmrl.envs import wrappers
from symmrl.nets import count_params, make_actor_critic, param_counts
from symmrl.ppo.config import PPOConfig, TrainConfig


@pytest.fixture(scope="module")
def pure():
    return E.make("dribble", randomize=False)


def _symmetry(pure, frames):
    return wrappers.ObsHistory(pure, frames).symmetry


def test_the_history_wrapper_keeps_the_declared_adaptation_rep(pure):
    sym = _symmetry(pure, 15)
    assert sym.obs.size == 1170 and sym.adaptation.size == 6
    x = np.random.default_rng(0).normal(size=(3, 6))
    np.testing.assert_array_equal(sym.adaptation(x), dro.EXTRAS_SPEC.rep(x))


def test_eqic_with_the_module_is_exactly_equivariant(pure):
    """π(g·s) = g·π(s) with the module (2 frames, small widths); the latent is itself
    equivariant, the mean reads it, and the gradient reaches it. The dense nets with
    the same module are not equivariant (the check can fail)."""
    sym = _symmetry(pure, 2)
    x = jax.random.normal(jax.random.PRNGKey(1), (8, sym.obs.size))
    ac = make_actor_critic("equivariant", sym, (16, 8), (16,), adaptation_hidden=(8,))
    mlp = make_actor_critic("mlp", sym, (16, 8), (16,), adaptation_hidden=(8,))
    adapt = ac.actor.adaptation_module()

    @jax.jit
    def run(key):
        params = ac.init(key)
        actor = params["actor"]
        mean, _ = ac.actor_apply(actor, x)
        mean_m, _ = ac.actor_apply(actor, sym.obs(x))
        lat_p = {"params": actor["params"]["adaptation"]}
        lat, lat_m = adapt.apply(lat_p, x), adapt.apply(lat_p, sym.obs(x))
        cut = jax.tree.map(jnp.zeros_like, actor["params"]["adaptation"])
        off, _ = ac.actor_apply({"params": {**actor["params"], "adaptation": cut}}, x)
        grad = jax.grad(lambda p: jnp.sum(ac.actor_apply(p, x)[0] ** 2))(actor)
        mp = mlp.actor.init(key, x)
        m, _ = mlp.actor_apply(mp, x)
        m_m, _ = mlp.actor_apply(mp, sym.obs(x))
        return params, mean, mean_m, lat, lat_m, off, grad, mp, m, m_m

    params, mean, mean_m, lat, lat_m, off, grad, mp, m, m_m = run(jax.random.PRNGKey(0))
    assert count_params(params) == param_counts(ac)[0]
    err = float(jnp.abs(mean_m - sym.action(mean)).max())
    assert err < 1e-5 * max(1.0, float(jnp.abs(mean).max()))  # measured ~1e-7
    np.testing.assert_allclose(lat_m, sym.adaptation(lat), atol=1e-5)
    assert float(jnp.abs(lat).max()) > 1e-3
    assert float(jnp.abs(off - mean).max()) > 1e-4  # the mean reads the latent
    g = max(float(jnp.abs(v).max()) for v in jax.tree.leaves(grad["params"]["adaptation"]))
    assert g > 0  # trained end to end
    dense_ac, dense = ac.export_dense(params)
    np.testing.assert_allclose(dense_ac.actor_apply(dense["actor"], x)[0], mean, atol=1e-5)
    assert count_params(mp) == param_counts(mlp.actor, sym.obs.size)[0]
    assert float(jnp.abs(m_m - sym.action(m)).max()) > 1e-2


def _plus_minus(rep):
    """(n+, n−): the dimensions of the ±1 eigenspaces of the mirror, from its trace."""
    tr = int(round(np.trace(rep(np.eye(rep.size)))))
    return (rep.size + tr) // 2, (rep.size - tr) // 2


def test_parameter_counts_as_designed(pure):
    """The reference's sizes: actor [512, 256, 128] on history ⊕ latent, module [256, 128]
    → 6, critic [512, 256, 128]. Dense: 1,101,854 actor (333,446 of them the module's) +
    766,977 critic. eqic: each layer's free weights are n+(in)·n+(out) + n−(in)·n−(out)
    (the mirror's eigenspaces), its biases n+(out), and one log-std per joint orbit."""
    sym = _symmetry(pure, 15)
    dense = lambda widths: sum(a * b + b for a, b in itertools.pairwise(widths))
    module = dense((1170, 256, 128, 6))
    actor = module + dense((1176, 512, 256, 128, 12)) + 12
    critic = dense((1176, 512, 256, 128, 1))
    assert (module, actor, critic) == (333_446, 1_101_854, 766_977)
    mlp = make_actor_critic("mlp", sym, (512, 256, 128), (512, 256, 128),
                            adaptation_hidden=(256, 128))
    assert param_counts(mlp) == (actor + critic, actor + critic)
    ac = make_actor_critic("equivariant", sym, (512, 256, 128), (512, 256, 128),
                           adaptation_hidden=(256, 128))

    def free(pm_in, widths, out):
        layers = [pm_in] + [(w // 2, w // 2) for w in widths] + [out]
        return sum(a[0] * b[0] + a[1] * b[1] + b[0] for a, b in itertools.pairwise(layers))

    obs, lat, act = _plus_minus(sym.obs), _plus_minus(sym.adaptation), _plus_minus(sym.action)
    assert lat == (4, 2) and act == (6, 6)
    mean_in = (obs[0] + lat[0], obs[1] + lat[1])
    want = (free(obs, (256, 128), lat) + free(mean_in, (512, 256, 128), act) + 6
            + free(_plus_minus(sym.critic_obs), (512, 256, 128), (1, 0)))
    assert param_counts(ac) == (want, actor + critic)
    without = make_actor_critic("equivariant", sym, (512, 256, 128), (512, 256, 128))
    assert param_counts(ac)[0] - param_counts(without)[0] == (
        free(obs, (256, 128), lat) + lat[0] * 256 + lat[1] * 256)


def test_settings_and_errors(pure):
    assert PPOConfig().adaptation_hidden == ()
    with pytest.raises(ValueError, match="adaptation_hidden"):
        PPOConfig(adaptation_hidden=(0,))
    probe = E.make("probe")
    assert probe.symmetry.adaptation is None
    with pytest.raises(ValueError, match="declares no adaptation"):
        make_actor_critic("mlp", probe.symmetry, (8,), (8,), adaptation_hidden=(8,))
    with pytest.raises(ValueError, match="multiple"):
        make_actor_critic("equivariant", _symmetry(pure, 2), (8,), (8,), adaptation_hidden=(7,))
    from symmrl import assets
    from symmrl.train import load_yaml_config  # the dribble preset turns the module on

    cfg = load_yaml_config(assets.preset("dribble"))
    assert isinstance(cfg, TrainConfig) and cfg.ppo.adaptation_hidden == (256, 128)


@pytest.mark.slow  # ~5 min on 2 cores: the train compile and two eval conditions
def test_dribble_train_and_eval_with_the_module(tmp_path):
    """eqic on dribble with the preset's module (small widths): the saved policy rebuilds
    the module (policy.yaml names it), eval runs the protocol, export writes it out."""
    import json

    import yaml

    from symmrl import eval as ev
    from symmrl import export, train

    argv = ["--task", "dribble", "--variant", "eqic", "--total-steps", "64",
            "--out", str(tmp_path), "--name", "dr", "--actor-hidden", "16", "--critic-hidden",
            "16", "--adaptation-hidden", "8", "--num-envs", "4", "--num-steps", "8",
            "--num-minibatches", "2", "--num-epochs", "1", "--no-progress",
            "--env", "episode_length=6"]
    assert train.main(argv) == 0
    run = tmp_path / "dr"
    meta = yaml.safe_load((run / "policy" / "policy.yaml").read_text())
    assert meta["adaptation_hidden"] == [8]
    assert ev.main(["--run", str(run), "--num-envs", "2", "--episodes", "1"]) == 0
    res = json.loads((run / "eval.json").read_text())
    assert {"left", "right", "rsi", "all"} <= set(res["summary"])
    assert res["summary"]["left"]["episodes"]["mean"] == 2
    # and it exports, the adaptation module included (tests/test_export.py checks the
    # exported numbers)
    from symmrl.ppo import policy_io

    saved = policy_io.load(str(run))
    exported = export.exported_policy(saved.meta, saved.tree)
    assert len(exported.adapt_kernels) == 2 and exported.adapt_kernels[0].shape[1] == 8
