"""Checkpoint round trip, keep-last-k, and exact resume on the probe task."""

import csv
import dataclasses
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np

from symmrl.ppo.checkpoint import Checkpointer
from symmrl.ppo.config import PPOConfig, TrainConfig
from symmrl.ppo.policy_io import restore_portable
from symmrl.train import build, run

TINY = PPOConfig(num_envs=8, num_steps=4, num_minibatches=2, num_epochs=2,
                 actor_hidden=(8,), critic_hidden=(8,), learning_rate=1e-3)


def _cfg(tmp_path, name, updates, **kw):
    return TrainConfig(task="probe", variant="ppo", total_steps=updates * TINY.batch_size,
                       seed=5, updates_per_call=2, checkpoint_every=2, keep_checkpoints=2,
                       out=str(tmp_path), name=name, progress=False, ppo=TINY, **kw)


def _leaves_equal(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb, strict=True):
        assert np.asarray(x).dtype == np.asarray(y).dtype
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_round_trip_and_keep_last(tmp_path):
    _, trainer = build(_cfg(tmp_path, "x", 1))
    state = trainer.init_seeds(0, 1)
    ck = Checkpointer(str(tmp_path / "ck"), keep=2)
    for step in (1, 2, 3):
        ck.save(step, state)
    assert ck.all_steps() == [2, 3]
    # a half-written save (orbax writes to a temporary dir, renamed when complete)
    os.makedirs(tmp_path / "ck" / "4.orbax-checkpoint-tmp-1")
    ck2 = Checkpointer(str(tmp_path / "ck"), keep=2)
    assert ck2.latest_step() == 3
    fresh = trainer.init_seeds(1, 1)
    _leaves_equal(ck2.restore(fresh), state)


def _rows(run_dir):
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        return [{k: v for k, v in r.items() if k not in ("wall_time", "sps")}
                for r in csv.DictReader(f)]


def test_resume_reproduces_uninterrupted_run(tmp_path):
    full = run(_cfg(tmp_path, "full", 4))
    part_cfg = _cfg(tmp_path, "part", 2)
    part = run(part_cfg)
    resumed = run(dataclasses.replace(part_cfg, total_steps=4 * TINY.batch_size), resume=part)
    assert resumed == part
    _, trainer = build(part_cfg)
    target = trainer.init_seeds(0, 1)
    a = Checkpointer(os.path.join(full, "checkpoints")).restore(target)
    b = Checkpointer(os.path.join(part, "checkpoints")).restore(target)
    assert int(a.update) == int(b.update) == 4
    _leaves_equal(a, b)  # params, optimiser, normalisers, env state, key: bit for bit
    assert _rows(full) == _rows(part)
    assert len(_rows(part)) == 4
    assert os.path.exists(os.path.join(part, "policy", "policy.yaml"))
    # --checkpoint-physics none: the learner and the persistent info (the probe's DR
    # draws) only; restored, the envs start new episodes, and the learner goes on
    light_cfg = dataclasses.replace(part_cfg, name="light", checkpoint_physics="none")
    light = run(light_cfg)
    ck = Checkpointer(os.path.join(light, "checkpoints"))
    env_keys = [k for k in ck._saved_shapes(2) if k.startswith(".env_state")]
    assert env_keys and all(k.startswith(".env_state.info['dr']") for k in env_keys), env_keys
    fresh = trainer.init_seeds(5, 1)  # the run's seed: the target's envs are its start's
    got = ck.restore(fresh)
    want = Checkpointer(os.path.join(full, "checkpoints")).restore(target, step=2)
    for f in ("params", "opt_state", "obs_stats", "critic_stats", "key", "learning_rate",
              "update"):
        _leaves_equal(getattr(got, f), getattr(want, f))
    _leaves_equal(got.env_state, fresh.env_state)
    assert not np.array_equal(got.env_state.obs, want.env_state.obs)
    assert _rows(light) == _rows(full)[:2]  # (`--resume` restores it as above: `_restore`)


def test_policy_saved_on_other_devices_restores_here(tmp_path):
    """A tree saved from arrays sharded over 2 devices (as a GPU run saves them) restores
    on this 1-device process; orbax's plain restore() refuses it (topology mismatch)."""
    path = str(tmp_path / "p")
    saver = textwrap.dedent(f"""
        import os
        os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
        import jax, jax.numpy as jnp, numpy as np, orbax.checkpoint as ocp
        from jax.sharding import Mesh, NamedSharding, PartitionSpec as P
        mesh = Mesh(np.array(jax.devices()), ("env",))
        tree = {{"x": jax.device_put(jnp.arange(8.0), NamedSharding(mesh, P("env"))),
                 "y": {{"z": jax.device_put(jnp.ones(3), NamedSharding(mesh, P()))}}}}
        c = ocp.StandardCheckpointer()
        c.save({path!r}, tree)
        c.wait_until_finished()
    """)
    subprocess.run([sys.executable, "-c", saver], check=True, timeout=120,
                   env={k: v for k, v in os.environ.items() if k != "XLA_FLAGS"})
    out = restore_portable(path)
    np.testing.assert_array_equal(out["x"], np.arange(8.0))
    np.testing.assert_array_equal(out["y"]["z"], np.ones(3))
    assert out["x"].devices() == {jax.devices()[0]}
