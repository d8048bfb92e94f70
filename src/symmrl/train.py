"""``python -m symmrl.train``: train PPO / PPOaug / PPOeqic on a registered task.

Examples::

  python -m symmrl.train --task stand_turn --variant eqic --config configs/stand_turn.yaml
  python -m symmrl.train --task probe --variant aug --config configs/probe.yaml --seeds 3
  python -m symmrl.train --resume runs/probe-aug-s13-20250101-120000 --total-steps 200000

Settings are resolved as: dataclass defaults (reference stand-turning values) < the YAML
preset (``--config``; or, when resuming, the run's own ``config.yaml``) < command-line
flags. The run directory holds ``config.yaml`` (resolved), ``metrics.csv``, ``tb/``
(TensorBoard), ``checkpoints/`` (orbax; the full train state incl. env state and keys)
and, at the end, ``policy/`` (normaliser + actor parameters, dense export for eqic).
``--time-limit SECONDS``, SIGTERM or Ctrl-C stop at the next host call and still write
the checkpoint and ``policy/``; ``--resume`` goes on from there. Non-finite parameters
stop the run at once (`TrainingDiverged`, exit code 1) and are not saved.

This module is the Python outside: it builds the env and `Trainer`, then alternates
jitted calls of ``updates_per_call`` PPO updates with logging and checkpoints.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Sequence
from typing import Annotated, Any

import numpy as np
import tyro
import yaml

from symmrl import cli, compile_cache
from symmrl.config import merge_overrides
from symmrl.ppo.config import PPOConfig, TrainConfig, from_dict, to_dict

# Fields a resumed run may change; anything else would make it a different run.
RESUMABLE = ("total_steps", "progress", "checkpoint_every", "keep_checkpoints",
             "updates_per_call", "out", "name", "devices", "distributed", "time_limit",
             "compile_cache")


@dataclasses.dataclass(frozen=True)
class TrainCLI:
    """Train PPO (ppo), PPO with mirrored minibatches (aug) or equivariant PPO (eqic)."""

    train: Annotated[TrainConfig, tyro.conf.OmitArgPrefixes]
    config: str | None = None
    """YAML preset (configs/<task>.yaml): a partial TrainConfig, optional 'env:' section."""
    resume: str | None = None
    """Continue the run in this directory from its latest checkpoint (same numbers)."""
    env: tuple[str, ...] = ()
    """Task overrides KEY=VALUE (values read as YAML; KEY.SUB=VALUE for nested settings) on
    top of the preset's 'env:' section, e.g. --env physics=fast reward_scales.upright=2.0;
    unknown keys are errors. The task's settings are listed above."""


def load_yaml_config(path: str, base: TrainConfig | None = None) -> TrainConfig:
    """A `TrainConfig` from a YAML preset on top of ``base`` (unknown keys are errors)."""
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    return from_dict(TrainConfig, data, base, where=os.path.basename(path))


def parse_args(argv: Sequence[str] | None = None) -> tuple[TrainConfig, str | None]:
    """Parses the command line into ``(config, resume_dir)``.

    Raises:
      ValueError: on a bad value (the message names the allowed ones).
      SystemExit: from tyro on unknown flags or --help.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--config", default=None)
    pre.add_argument("--resume", default=None)
    pre.add_argument("--task", default=None)
    known, _ = pre.parse_known_args(argv)
    base = TrainConfig()
    if known.resume:
        path = os.path.join(known.resume, "config.yaml")
        if not os.path.exists(path):
            raise ValueError(f"--resume {known.resume}: no config.yaml there (not a run dir?)")
        base = load_yaml_config(path)
    elif known.config:
        if not os.path.exists(known.config):
            raise ValueError(f"--config {known.config}: no such file")
        base = load_yaml_config(known.config)
    task = known.task or base.task
    description = (
        f"{TrainCLI.__doc__}\n\ntasks: {', '.join(cli.task_names())}.\n\nvariants: ppo (MLP "
        "actor-critic), aug (MLPs + minibatches augmented with their mirror images), eqic "
        "(equivariant actor with tied std, invariant critic)\n\n" + cli.task_help(task)
    )
    args = tyro.cli(TrainCLI, args=argv, description=description,
                    default=TrainCLI(train=base, config=known.config, resume=known.resume))
    cfg = args.train
    cli.check_task(cfg.task)
    if args.env:
        if args.resume:
            raise ValueError("cannot change env when resuming (--env); the run keeps its own")
        cfg = dataclasses.replace(cfg, env=merge_overrides(cfg.env_overrides,
                                                           cli.parse_overrides(args.env)))
    if args.resume:
        changed = [f.name for f in dataclasses.fields(TrainConfig)
                   if f.name not in RESUMABLE and getattr(cfg, f.name) != getattr(base, f.name)]
        if changed:
            raise ValueError(f"cannot change {', '.join(changed)} when resuming; only "
                             f"{', '.join(RESUMABLE)} may differ")
    return cfg, args.resume


def _new_run_dir(cfg: TrainConfig) -> str:
    name = cfg.name or (f"{cfg.task}-{cfg.variant}-s{cfg.seed}-"
                        f"{datetime.datetime.now().strftime('%Y%m%d-%H%M%S-%f')}")
    run_dir = os.path.join(cfg.out, name)
    if os.path.exists(os.path.join(run_dir, "config.yaml")):
        raise ValueError(f"run directory {run_dir} already holds a run; use --resume {run_dir}")
    os.makedirs(run_dir, exist_ok=True)
    return run_dir


class _StopFlag:
    """Asks the training loop to stop at the next host call: after ``time_limit`` seconds
    (0: never) or on SIGTERM / SIGINT, so that ``timeout`` or Ctrl-C still leave a final
    checkpoint and policy. A second signal interrupts at once."""

    def __init__(self, time_limit: float):
        self.deadline = time.monotonic() + time_limit if time_limit else None
        self.signal: str | None = None
        self.old: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self.old[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        if self.signal is not None:  # second signal: the previous behaviour
            self.restore()
            signal.raise_signal(signum)
        self.signal = signal.Signals(signum).name

    def reason(self) -> str | None:
        if self.signal:
            return self.signal
        if self.deadline is not None and time.monotonic() >= self.deadline:
            return "time limit"
        return None

    def restore(self) -> None:
        for sig, handler in self.old.items():
            signal.signal(sig, handler)
        self.old = {}


class TrainingDiverged(RuntimeError):
    """The parameters of a seed became non-finite; the run stopped without saving them."""


def finite_seeds(params: Any, seeds: int) -> np.ndarray:
    """``[seeds]`` bools: every parameter of that seed is finite (leaves ``[S, ...]`` when
    ``seeds > 1``)."""
    import jax

    from symmrl.envs.wrappers import all_finite

    return np.asarray(jax.vmap(all_finite)(params) if seeds > 1 else all_finite(params)[None])


def build(cfg: TrainConfig):
    """The env and `Trainer` of a config."""
    from symmrl.envs import make
    from symmrl.ppo.train import Trainer

    cli.check_task(cfg.task)
    env = make(cfg.task, num_envs=cfg.ppo.num_envs, **cfg.env_overrides)
    return env, Trainer(env, cfg.ppo, cfg.variant)


def run(cfg: TrainConfig, resume: str | None = None, built: tuple | None = None) -> str:
    """Trains (or continues) a run; returns its directory. ``built``: `build(cfg)`."""
    from symmrl.ppo import parallel, policy_io
    from symmrl.ppo.checkpoint import Checkpointer
    from symmrl.ppo.logging import RunLogger

    warnings.filterwarnings("ignore", message="Some donated buffers were not usable")
    _, trainer = built or build(cfg)
    run_dir = resume or _new_run_dir(cfg)
    mesh = parallel.make_mesh(cfg.devices or None)
    parallel.check_divisible(cfg.ppo.num_envs, mesh)
    state = trainer.init_seeds(cfg.seed, cfg.seeds)
    ckpt = Checkpointer(os.path.join(run_dir, "checkpoints"), cfg.keep_checkpoints)
    start = 0
    if resume:
        state = ckpt.restore(state)
        start = int(np.max(np.asarray(state.update)))
    state = parallel.shard_state(state, mesh, cfg.seeds)
    with open(os.path.join(run_dir, "config.yaml"), "w") as f:
        yaml.safe_dump(to_dict(cfg), f, sort_keys=False)
    total = cfg.num_updates
    log = RunLogger(run_dir, total, cfg.ppo.batch_size, cfg.seeds, start, cfg.progress)
    log.write(f"run dir {run_dir}: {cfg.task} / {cfg.variant}, {cfg.seeds} seed(s), "
              f"updates {start}->{total}, {mesh.devices.size} {mesh.devices.flat[0].platform} "
              f"device(s)")
    runners: dict[int, Any] = {}
    u = start
    stop = _StopFlag(cfg.time_limit)
    try:
        while u < total:
            k = min(cfg.updates_per_call, total - u)
            if cfg.checkpoint_every:  # land exactly on checkpoint steps (same chunks on resume)
                k = min(k, cfg.checkpoint_every - u % cfg.checkpoint_every)
            if k not in runners:
                runners[k] = parallel.sharded_runner(trainer, k, mesh, state, cfg.seeds)
            state, metrics = runners[k](state)
            log.log_updates(u, metrics)
            ok = finite_seeds(state.params, cfg.seeds)
            if not ok.all():
                last = ckpt.latest_step()
                msg = (f"the parameters of seed(s) {[cfg.seed + int(i) for i in np.flatnonzero(~ok)]} "
                       f"became non-finite during updates {u + 1}-{u + k}; stopped without "
                       f"saving them (metrics.csv holds the updates up to there). "
                       + (f"The last checkpoint is update {last}." if last is not None else
                          "No checkpoint was written before."))
                log.write(f"error: {msg}")
                raise TrainingDiverged(msg)
            u += k
            if u == total or (cfg.checkpoint_every and u % cfg.checkpoint_every == 0):
                ckpt.save(u, state)
            if stop.reason():
                break
        if u < total:
            log.write(f"stopped early ({stop.reason()}) at update {u}/{total}; "
                      f"continue with --resume {run_dir}")
        if ckpt.latest_step() != u:
            ckpt.save(u, state)
        policy_io.save(os.path.join(run_dir, "policy"), trainer, state,
                       policy_io.policy_meta(cfg, trainer))
    finally:
        stop.restore()
        log.close()
        ckpt.close()
    print(f"done: {run_dir}", flush=True)
    return run_dir


def _setup(argv: Sequence[str] | None):
    cfg, resume = parse_args(argv)
    from symmrl.ppo import parallel

    compile_cache.enable(cfg.compile_cache)
    if cfg.distributed:
        parallel.initialize_distributed()
    built = build(cfg)
    parallel.check_divisible(cfg.ppo.num_envs, parallel.make_mesh(cfg.devices or None))
    return cfg, resume, built


def main(argv: Sequence[str] | None = None) -> int:
    """The command; bad settings print ``error: ...`` and return 2 (no traceback)."""
    setup, code = cli.call(_setup, argv)
    if code is not None:
        return code
    cfg, resume, built = setup
    try:
        run(cfg, resume, built)
    except TrainingDiverged as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


__all__ = [
    "PPOConfig",
    "TrainCLI",
    "TrainConfig",
    "TrainingDiverged",
    "build",
    "finite_seeds",
    "load_yaml_config",
    "main",
    "parse_args",
    "run",
]

if __name__ == "__main__":
    sys.exit(main())
