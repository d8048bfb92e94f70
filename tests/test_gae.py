"""GAE against hand-worked numbers, with termination and truncation (symmrl.ppo.gae)."""

import jax.numpy as jnp
import numpy as np

from symmrl.ppo.gae import gae, normalize_advantages


def _case():
    # [T=3, B=2]; gamma = lambda = 0.5 so the numbers are easy to check by hand.
    rewards = jnp.array([[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]])
    values = jnp.array([[0.5, 1.0], [1.0, 1.0], [1.5, 1.0]])
    # env 0: V(s_{t+1}) then the bootstrap V(s_3) = 2; env 1: 9 at t=0 must be ignored
    # (terminated), 4 at t=1 is V(final obs) of a truncated episode, 2 the bootstrap.
    next_values = jnp.array([[1.0, 9.0], [1.5, 4.0], [2.0, 2.0]])
    terminated = jnp.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    truncated = jnp.array([[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    return rewards, values, next_values, terminated, truncated


def test_gae_hand_worked():
    adv, ret = gae(*_case(), gamma=0.5, lam=0.5)
    # env 0: deltas 1.0, 1.75, 2.5; A2 = 2.5, A1 = 1.75 + .25*2.5, A0 = 1 + .25*A1
    # env 1: delta0 = 1 - 1 = 0 (terminated: no bootstrap); delta1 = 1 + .5*4 - 1 = 2
    #        (truncated: bootstraps from V(final obs)); delta2 = 1 + .5*2 - 1 = 1;
    #        both episode ends cut the recursion.
    want = np.array([[1.59375, 0.0], [2.375, 2.0], [2.5, 1.0]])
    np.testing.assert_allclose(adv, want, rtol=1e-6)
    np.testing.assert_allclose(ret, want + np.asarray(_case()[1]), rtol=1e-6)


def test_truncation_is_not_termination():
    r, v, nv, term, trunc = _case()
    adv_ok, _ = gae(r, v, nv, term, trunc, 0.5, 0.5)
    adv_bad, _ = gae(r, v, nv, jnp.maximum(term, trunc), jnp.zeros_like(trunc), 0.5, 0.5)
    assert float(adv_ok[1, 1]) == 2.0 and float(adv_bad[1, 1]) == 0.0


def test_gamma_one_lambda_one_is_monte_carlo():
    r = jnp.array([[1.0], [2.0], [3.0]])
    v = jnp.zeros((3, 1))
    z = jnp.zeros((3, 1))
    adv, _ = gae(r, v, z, z, z, 1.0, 1.0)
    np.testing.assert_allclose(adv[:, 0], [6.0, 5.0, 3.0])


def test_normalize_advantages():
    a = jnp.array([[1.0, 2.0], [3.0, 4.0]])
    n = normalize_advantages(a)
    np.testing.assert_allclose(float(n.mean()), 0.0, atol=1e-7)
    np.testing.assert_allclose(float(n.std(ddof=1)), 1.0, rtol=1e-6)
