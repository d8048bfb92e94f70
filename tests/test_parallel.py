"""Data parallelism (symmrl.ppo.parallel): updates on 4 simulated CPU devices match 1 device.

The device count of the CPU backend is fixed when jax starts, so the comparison runs in a
subprocess with ``XLA_FLAGS=--xla_force_host_platform_device_count=4``.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    from symmrl.envs import make
    from symmrl.ppo import parallel
    from symmrl.ppo.config import PPOConfig
    from symmrl.ppo.train import Trainer

    seeds = int(sys.argv[1])
    cfg = PPOConfig(num_envs=16, num_steps=4, num_minibatches=2, num_epochs=2,
                    actor_hidden=(16,), critic_hidden=(16,), learning_rate=1e-3)
    trainer = Trainer(make("probe", num_envs=cfg.num_envs), cfg, "aug")
    s0 = trainer.init_seeds(0, seeds)
    out = {}
    for n in (1, 4):
        mesh = parallel.make_mesh(n)
        st = parallel.shard_state(jax.tree.map(lambda x: x.copy(), s0), mesh, seeds)
        st, metrics = parallel.sharded_runner(trainer, 2, mesh, st, seeds)(st)
        out[n] = (st, metrics, len(st.env_state.obs.sharding.device_set))
    diff = max(float(np.abs(np.asarray(a) - np.asarray(b)).max())
               for a, b in zip(jax.tree.leaves(out[1][0].params),
                               jax.tree.leaves(out[4][0].params)))
    scale = max(float(np.abs(np.asarray(a)).max()) for a in jax.tree.leaves(out[1][0].params))
    moved = max(float(np.abs(np.asarray(a) - np.asarray(b)).max())
                for a, b in zip(jax.tree.leaves(s0.params), jax.tree.leaves(out[1][0].params)))
    ret = [float(np.nan_to_num(np.asarray(out[n][1]["rollout/reward"]).mean())) for n in (1, 4)]
    print(json.dumps({"diff": diff, "scale": scale, "moved": moved, "devices": out[4][2],
                      "reward": ret}))
""")


def _run(seeds: int) -> dict:
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(seeds)], check=False, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


# slow (since session 18; ~25-30 s on 2 cores: a subprocess compiles the update for 1 and
# for 4 devices) to keep the default suite under CI's 10 minutes; the default suite keeps
# the device-count checks below. Run it after a change to symmrl.ppo.parallel.
@pytest.mark.slow
@pytest.mark.parametrize("seeds", [1, 2])
def test_four_devices_match_one(seeds):
    r = _run(seeds)
    assert r["devices"] == 4  # the env batch really is split over 4 devices
    assert r["moved"] > 1e-4  # the updates changed the parameters
    # equal up to the order of floating-point reductions
    assert r["diff"] <= 1e-5 * max(1.0, r["scale"]), r
    assert abs(r["reward"][0] - r["reward"][1]) <= 1e-5 * max(1.0, abs(r["reward"][0]))


def test_bad_device_count_and_divisibility():
    from symmrl.ppo import parallel

    with pytest.raises(ValueError, match="choose 1.."):
        parallel.make_mesh(10_000)
    mesh = parallel.make_mesh(1)
    parallel.check_divisible(8, mesh)


def test_train_cli_rejects_unavailable_devices(capsys, tmp_path):
    from symmrl.train import main

    rc = main(["--task", "probe", "--variant", "ppo", "--num-envs", "8", "--num-steps", "4",
               "--total-steps", "64", "--devices", "64", "--out", str(tmp_path)])
    assert rc == 2
    assert "--devices 64 is not available" in capsys.readouterr().err
