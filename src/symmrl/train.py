"""``python -m symmrl.train``: train PPO / PPOaug / PPOeqic / PPO + mirror loss on a task.

Examples::

  python -m symmrl.train --task stand_turn --variant eqic --config stand_turn
  python -m symmrl.train --task probe --variant aug --config probe --seeds 3
  python -m symmrl.train --resume runs/probe-aug-s13-20250101-120000 --total-steps 200000

Settings are resolved as: dataclass defaults (reference stand-turning values) < the YAML
preset (``--config``, a shipped preset by name or a file; without it the task's own
preset, e.g. ``configs/stand_turn.yaml``; when resuming, the run's own ``config.yaml``,
and ``--config`` is an error) <
command-line flags. On a CPU, without ``--config`` or ``--resume``, the preset is shrunk
to a small first run (see `cpu_first_run`). The run directory holds ``config.yaml`` (resolved), ``metrics.csv``, ``tb/``
(TensorBoard), ``checkpoints/`` (orbax; the full train state incl. env state and keys)
and, at the end, ``policy/`` (normaliser + actor parameters, dense export for eqic).
``--time-limit SECONDS``, SIGTERM or Ctrl-C stop at the next host call and still write
the checkpoint and ``policy/`` (exit code 3); ``--resume`` goes on from there. A second
SIGTERM / Ctrl-C exits at once without saving (exit code 128 + the signal's number).
Non-finite parameters stop the run at once (`TrainingDiverged`, exit code 1) and are not
saved.

Run directories (`claim_run_dir`): a process locks its run directory (`RunLock`); a new
run refuses one that holds a run, and starts afresh in one whose run ended before its
first checkpoint; ``--resume`` restores the newest readable checkpoint
(`symmrl.ppo.checkpoint.Checkpointer.restore_latest`), refuses a ``config.yaml`` edited
since (the checkpoint stores the settings) and takes ``--learning-rate`` as a logged
override of the state's step size (``RUN_DIR/overrides.yaml``).

This module is the Python outside: it builds the env and `Trainer`, compiles one program
of up to ``updates_per_call`` PPO updates (`symmrl.ppo.parallel.sharded_loop`), then
alternates calls of it with logging and checkpoints. Each call does as many updates as
fit in about `CALL_SECONDS` of wall time (measured on the previous call), so a signal is
answered within about that long.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import shutil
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

from symmrl import assets, cli, compile_cache
from symmrl._threads import Background, in_thread
from symmrl.config import merge_overrides
from symmrl.ppo.config import PPOConfig, TrainConfig, from_dict, to_dict

EXIT_DONE, EXIT_DIVERGED, EXIT_USAGE, EXIT_STOPPED = 0, 1, 2, 3
"""Exit codes of the command; a second signal N exits with 128 + N."""
EXIT_CODES = (
    "exit codes: 0 finished; 1 diverged (non-finite parameters, not saved); 2 bad settings; "
    "3 stopped early by SIGTERM, Ctrl-C or --time-limit (checkpoint and policy saved; "
    "--resume RUN_DIR continues); 128+N a second signal N (130: Ctrl-C, 143: SIGTERM) "
    "ended it at once, without saving")

CALL_SECONDS = 10.0
"""Wall-time target of one host call: it does as many updates (at most updates_per_call)
as the previous call's rate fits into this, so signals are answered about this soon."""

CPU_FIRST_RUN = {"num_envs": 64, "updates": 100, "checkpoint_every": 50}
"""Defaults on a CPU when no --config / --resume is given: a few minutes, not days."""

COMPILE_SECONDS = {("cpu", "probe"): 10, ("cpu", "dribble"): 80, ("cpu", None): 45,
                   ("gpu", None): 60, (None, None): 30}
"""Rough first-time compile times of one training program, s (2-core CPU; H100): the
legged tasks take 45-55 s on the CPU (stand_turn 45, door 55 with one core each for two
runs, session 16), dribble 78 s (its CPU first run, session 17; 110 s on one core), 60-100 s
on a GPU; the probe task ~10 s."""

# Fields a resumed run may change; anything else would make it a different run.
RESUMABLE = ("total_steps", "progress", "checkpoint_every", "keep_checkpoints",
             "checkpoint_physics",
             "updates_per_call", "out", "name", "devices", "distributed", "time_limit",
             "compile_cache")
OVERRIDABLE = ("ppo.learning_rate",)
"""Settings a resume may change as a logged override of the checkpoint's state (the
step size lives in `TrainState.learning_rate`): the way out of a divergence."""
LOCK = ".lock"
"""The run directory's lock file (`RunLock`)."""


class RunDirError(ValueError):
    """A run directory that cannot be used as asked (in use, holds a run, unreadable)."""


def resume_changes(before: TrainConfig, after: TrainConfig,
                   allowed: Sequence[str] = RESUMABLE + OVERRIDABLE) -> list[str]:
    """The settings (``ppo.gamma``, ``env``, ...) that differ between two configs of a
    run, but those in ``allowed``."""
    a, b = to_dict(before), to_dict(after)
    out = []
    for key in a:
        if key in allowed:
            continue
        if isinstance(a[key], dict) and key != "env":
            out += [f"{key}.{k}" for k in a[key] if f"{key}.{k}" not in allowed
                    and a[key][k] != b[key].get(k)]
        elif a[key] != b[key]:
            out.append(key)
    return out


@dataclasses.dataclass(frozen=True)
class TrainCLI:
    """Train PPO (ppo), PPO with mirrored minibatches (aug), equivariant PPO (eqic) or PPO
    with rsl_rl's mirror loss (mirror)."""

    train: Annotated[TrainConfig, tyro.conf.OmitArgPrefixes]
    config: str | None = None
    """YAML preset: a shipped preset by name (e.g. stand_turn) or a file; a partial
    TrainConfig, optional 'env:' section."""
    resume: str | None = None
    """Continue the run in this directory from its newest readable checkpoint (same
    numbers; its settings are kept: no --config or --env, --learning-rate is a logged
    override)."""
    env: tuple[str, ...] = ()
    """Task overrides KEY=VALUE (values read as YAML; KEY.SUB=VALUE for nested settings) on
    top of the preset's 'env:' section, e.g. --env physics=fast reward_scales.upright=2.0;
    unknown keys are errors. The task's settings are listed above."""


def _tasks() -> tuple[str, ...]:
    """The tasks that can be trained (not the planned ones)."""
    from symmrl.envs import names

    return names()


def _presets() -> tuple[str, ...]:
    """Shipped presets whose task exists (or that are not named after a task)."""
    from symmrl.envs import names

    planned = set(names(planned=True)) - set(_tasks())
    return tuple(p for p in assets.preset_names() if p not in planned)


check_task = cli.check_task


def load_yaml_config(path: str, base: TrainConfig | None = None) -> TrainConfig:
    """A `TrainConfig` from a YAML preset on top of ``base`` (unknown keys are errors).

    A preset may start from another: ``extends: NAME`` (a shipped preset, or a file
    relative to this one) loads that preset first and applies this file's keys on top,
    nested sections key by key (``ppo:``, ``env:``), e.g. ``configs/door_reference.yaml``
    is ``configs/door.yaml`` with the reference's PPO settings.

    Raises:
      ValueError: on unreadable YAML, an unknown key, a bad value, a preset that extends
        one that does not exist, or a cycle of ``extends``.
    """
    return _load_yaml_config(path, base, ())


def _load_yaml_config(path: str, base: TrainConfig | None,
                      chain: tuple[str, ...]) -> TrainConfig:
    where = os.path.basename(path)
    try:
        with open(path) as f:
            data = yaml.safe_load(f) or {}
    except yaml.YAMLError as e:
        raise ValueError(f"{path} is not valid YAML: {' '.join(str(e).split())}") from e
    except OSError as e:
        raise ValueError(f"cannot read {path}: {e.strerror or e}") from e
    if isinstance(data, dict) and "extends" in data:
        data = dict(data)
        parent = data.pop("extends")
        if not isinstance(parent, str) or not parent:
            raise ValueError(f"{where}: extends must be a preset name or a YAML file, "
                             f"got {parent!r}")
        local = os.path.join(os.path.dirname(os.path.abspath(path)), parent)
        if not local.endswith(".yaml"):
            local += ".yaml"
        parent_path = local if os.path.isfile(local) else assets.shipped_preset(parent)
        if parent_path is None:
            raise ValueError(f"{where}: extends {parent!r}: no such file next to it and no "
                             f"preset of that name; presets: {', '.join(_presets())}")
        here = os.path.realpath(path)
        if os.path.realpath(parent_path) in chain + (here,):
            names = [os.path.basename(p) for p in chain + (here, parent_path)]
            raise ValueError(f"{where}: extends makes a cycle: {' -> '.join(names)}")
        base = _load_yaml_config(parent_path, base, chain + (here,))
    return from_dict(TrainConfig, data, base, where=where)


def parse_args(argv: Sequence[str] | None = None) -> tuple[TrainConfig, str | None]:
    """Parses the command line into ``(config, resume_dir)``.

    Raises:
      ValueError: on a bad value (the message names the allowed ones).
      SystemExit: from tyro on unknown flags or --help.
    """
    cfg, resume, _ = _parse(argv)
    return cfg, resume


def _parse(argv: Sequence[str] | None) -> tuple[TrainConfig, str | None, str | None]:
    """`parse_args` plus the line that says the CPU first-run defaults are in use."""
    argv = list(sys.argv[1:] if argv is None else argv)
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--config", default=None)
    pre.add_argument("--resume", default=None)
    pre.add_argument("--task", default=None)
    pre.add_argument("--distributed", action="store_true")
    for flag in ("num-envs", "num-steps", "total-steps", "checkpoint-every"):
        pre.add_argument(f"--{flag}", f"--{flag.replace('-', '_')}", default=None)
    known, _ = pre.parse_known_args(argv)
    base, note = TrainConfig(), None
    if known.resume:
        if known.config:
            raise ValueError(
                f"--config cannot be combined with --resume: a resumed run keeps its own "
                f"settings ({os.path.join(known.resume, 'config.yaml')}); for other settings "
                "start a new run (--config, --name)")
        path = os.path.join(known.resume, "config.yaml")
        if not os.path.exists(path):
            raise ValueError(f"--resume {known.resume}: no config.yaml there (not a run dir?)")
        # the compile cache holds native code: never take its directory from the run dir
        base = dataclasses.replace(load_yaml_config(path),
                                   compile_cache=compile_cache.DEFAULT)
    elif known.config:
        base = load_yaml_config(assets.preset(known.config, listed=_presets()))
    else:
        # without --config, a task's shipped preset of the same name is the default (the
        # task's tuned recipe, e.g. configs/stand_turn.yaml); on a CPU, shrunk to a first run
        task = known.task or base.task
        if task in _presets():
            base = load_yaml_config(assets.preset(task))
            note = f"settings: the task's preset (--config {task}); --config NAME picks another"
        if not known.distributed and _platform() == "cpu":
            base, cpu_note = cpu_first_run(base, known)
            note = cpu_note or note
    description = (
        f"{TrainCLI.__doc__}\n\ntasks: {', '.join(_tasks())}.\n\npresets (--config NAME): "
        f"{', '.join(_presets())}.\n\nvariants: ppo (MLP actor-critic), aug (MLPs + "
        "minibatches augmented with their mirror images), eqic (equivariant actor with tied "
        "std, invariant critic), mirror (MLPs + rsl_rl's mirror loss on the action means, "
        "weight --mirror-loss-coef).\n\nOn a CPU without --config or --resume the defaults are a "
        f"small first run ({CPU_FIRST_RUN['num_envs']} envs, {CPU_FIRST_RUN['updates']} "
        "updates); --config stand_turn gives the full run (the task's preset), --config "
        "stand_turn_reference the reference's 5.9e9 steps.\n\n" + EXIT_CODES + ".\n\n"
        + cli.task_help(known.task or base.task)
    )
    args = cli.tyro_cli(TrainCLI, args=argv, description=description,
                    default=TrainCLI(train=base, config=known.config, resume=known.resume))
    cfg = args.train
    check_task(cfg.task)
    if args.env:
        if args.resume:
            raise ValueError("cannot change env when resuming (--env); the run keeps its own")
        cfg = dataclasses.replace(cfg, env=merge_overrides(cfg.env_overrides,
                                                           cli.parse_overrides(args.env)))
    if args.resume:
        changed = resume_changes(base, cfg)
        if changed:
            raise ValueError(f"cannot change {', '.join(changed)} when resuming; only "
                             f"{', '.join(RESUMABLE)} and ppo.learning_rate (a logged "
                             "override) may differ")
    return cfg, args.resume, note


def _platform() -> str:
    """The default JAX backend: ``cpu``, ``gpu`` or ``tpu`` (starts the backends)."""
    import jax

    return jax.default_backend()


def _positive_int(text: str | None) -> int | None:
    try:
        v = int(str(text).replace("_", ""))
    except ValueError:
        return None
    return v if v > 0 else None


def cpu_first_run(base: TrainConfig, flags: argparse.Namespace) -> tuple[TrainConfig, str]:
    """``base`` with the `CPU_FIRST_RUN` defaults (a flag given on the command line keeps
    its say: ``flags`` holds the pre-parsed ``num_envs``, ``num_steps``, ``total_steps``,
    ``checkpoint_every``), and the line that tells the user."""
    num_envs = _positive_int(flags.num_envs) or CPU_FIRST_RUN["num_envs"]
    num_steps = _positive_int(flags.num_steps) or base.ppo.num_steps
    updates = CPU_FIRST_RUN["updates"]
    cfg = dataclasses.replace(
        base, ppo=dataclasses.replace(base.ppo, num_envs=num_envs),
        total_steps=updates * num_envs * num_steps,
        checkpoint_every=CPU_FIRST_RUN["checkpoint_every"])
    changed = []
    if flags.num_envs is None:
        changed.append(f"{num_envs} envs (--num-envs; full run {base.ppo.num_envs})")
    if flags.total_steps is None:
        changed.append(f"{updates} updates = {cfg.total_steps:,} steps (--total-steps; full "
                       f"run {base.total_steps:,})")
    if flags.checkpoint_every is None:
        changed.append(f"checkpoint every {cfg.checkpoint_every} updates")
    task = getattr(flags, "task", None) or base.task
    preset = f"--config {task}" if task in _presets() else "a preset (--config NAME)"
    note = None
    if changed:
        note = ("no GPU found: small first-run defaults on this CPU: " + ", ".join(changed)
                + f". The full run: {preset} on a GPU (pip install 'symmrl[cuda12]'), or "
                "set these flags.")
    return cfg, note


def _new_run_dir(cfg: TrainConfig) -> str:
    """The directory of a new run, created (``--out`` / ``--name``)."""
    name = cfg.name or (f"{cfg.task}-{cfg.variant}-s{cfg.seed}-"
                        f"{datetime.datetime.now().strftime('%Y%m%d-%H%M%S-%f')}")
    run_dir = os.path.join(cfg.out, name)
    try:
        os.makedirs(run_dir, exist_ok=True)
    except OSError as e:
        raise RunDirError(f"cannot create the run directory {run_dir} (--out {cfg.out!r}, "
                          f"--name {name!r}): {e.strerror or e}") from e
    return run_dir


class RunLock:
    """An exclusive lock on a run directory (``fcntl.flock`` on its `LOCK` file), held
    while a process trains into it; the kernel releases it when the process ends, even
    by SIGKILL, so it never goes stale. With several JAX processes (``--distributed``)
    each locks its own file (``.lock.<process index>``).

    Raises:
      RunDirError: when another process holds it (the message names its pid).
    """

    def __init__(self, run_dir: str):
        self.fd = None
        try:
            import fcntl
        except ImportError:  # not a POSIX system: no lock
            return
        import jax

        name = LOCK if jax.process_count() == 1 else f"{LOCK}.{jax.process_index()}"
        path = os.path.join(run_dir, name)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise RunDirError(f"cannot write to the run directory {run_dir}: "
                              f"{e.strerror or e}") from e
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            other = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise RunDirError(
                f"run directory {run_dir} is in use by another training process (pid "
                f"{other}); wait for it to end, or pick another --name") from e
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self.fd, self._fcntl = fd, fcntl

    def release(self) -> None:
        if self.fd is not None:
            self._fcntl.flock(self.fd, self._fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None


_RUN_FILES = ("config.yaml", "metrics.csv", "tb", "checkpoints", "overrides.yaml")
"""What a run writes before its first checkpoint (cleared when it starts over)."""


def _checkpoint_steps(run_dir: str) -> list[int]:
    """The finished checkpoints of a run directory (orbax's step directories), sorted."""
    d = os.path.join(run_dir, "checkpoints")
    return sorted(int(n) for n in (os.listdir(d) if os.path.isdir(d) else ()) if n.isdigit())


def _start_over(run_dir: str, why: str) -> None:
    """Clears what a run left before its first checkpoint, saying so."""
    print(f"{run_dir}: {why}", flush=True)
    for name in _RUN_FILES:
        path = os.path.join(run_dir, name)
        if os.path.isdir(path):
            shutil.rmtree(path)
        elif os.path.exists(path):
            os.remove(path)


def claim_run_dir(run_dir: str, resume: bool) -> tuple[RunLock, bool]:
    """Locks ``run_dir`` and checks it fits the command: ``(lock, restore)``, where
    ``restore`` says a checkpoint is there to continue from.

    A new run refuses a directory that holds a run (a checkpoint or a policy). A
    directory whose run ended before its first checkpoint (only config.yaml, metrics,
    TensorBoard events) is a dead end no longer: a new run under the same name, or
    ``--resume``, starts it afresh there, with a message.

    Raises:
      RunDirError: in use by another process, holds a run (new), or holds a policy but
        no checkpoint (resume).
    """
    lock = RunLock(run_dir)
    try:
        steps = _checkpoint_steps(run_dir)
        has_policy = os.path.exists(os.path.join(run_dir, "policy"))
        if not resume:
            if steps or has_policy:
                what = (f"checkpoints up to update {steps[-1]}" if steps else "a policy")
                raise RunDirError(f"run directory {run_dir} already holds a run ({what}); "
                                  f"--resume {run_dir} continues it, another --name starts "
                                  "a new one")
            if any(os.path.exists(os.path.join(run_dir, n)) for n in _RUN_FILES):
                _start_over(run_dir, "holds a run that ended before its first checkpoint; "
                            "starting the new run afresh in it")
            return lock, False
        if steps:
            return lock, True
        if has_policy:
            raise RunDirError(f"--resume {run_dir}: it holds a policy but no checkpoint to "
                              "continue from (checkpoints/ is empty); start a new run with "
                              "another --name")
        _start_over(run_dir, "no checkpoint yet (the run ended before its first one): "
                    "starting it again from update 0 with its config.yaml")
        return lock, False
    except BaseException:
        lock.release()
        raise


class _StopFlag:
    """Asks the training loop to stop at the next host call: after ``time_limit`` seconds
    (0: never) or on SIGTERM / SIGINT, so that ``timeout`` or Ctrl-C still leave a final
    checkpoint and policy. A second signal exits the process at once (exit code
    128 + signal number), without saving; ``where`` names the run directory in the
    messages."""

    def __init__(self, time_limit: float, where: str = ""):
        self.deadline = time.monotonic() + time_limit if time_limit else None
        self.where = where
        self.busy = "the current host call"
        """What the first signal waits for (the loop sets it: compiling, a call)."""
        self.saved: int | None = None
        """The update of the newest checkpoint (the loop keeps it; for the messages)."""
        self.signal: str | None = None
        self.old: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self.old[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        name = signal.Signals(signum).name
        again = " (Ctrl-C)" if signum == signal.SIGINT else ""
        if self.signal is not None:  # second signal: out now
            last = self.saved
            _say(f"\n{name} again: exiting now without saving (exit code {128 + signum}); "
                 + (f"--resume {self.where} continues from update {last}\n"
                    if last is not None else "no checkpoint was written yet\n"))
            os._exit(128 + signum)
        self.signal = name
        _say(f"\n{name}: stopping after {self.busy} and saving; send it again{again} to exit "
             "at once without saving\n")

    def reason(self) -> str | None:
        if self.signal:
            return self.signal
        if self.deadline is not None and time.monotonic() >= self.deadline:
            return "time limit"
        return None

    def seconds_left(self) -> float | None:
        return None if self.deadline is None else self.deadline - time.monotonic()

    def restore(self) -> None:
        for sig, handler in self.old.items():
            signal.signal(sig, handler)
        self.old = {}


def _say(text: str) -> None:
    """Writes to stderr from a signal handler (no buffered-stream re-entry)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, RuntimeError):
            pass
    try:
        os.write(sys.stderr.fileno(), text.encode())
    except (OSError, ValueError, AttributeError):
        pass


def compile_estimate(task: str, platform: str) -> int:
    """A rough first-time compile time, s (`COMPILE_SECONDS`)."""
    for key in ((platform, task), (platform, None), (None, None)):
        if key in COMPILE_SECONDS:
            return COMPILE_SECONDS[key]
    return COMPILE_SECONDS[(None, None)]


def updates_this_call(u: int, cfg: TrainConfig, per_update: float | None,
                      seconds_left: float | None) -> int:
    """How many updates the next host call does: at most ``updates_per_call``, the rest of
    the run, up to the next checkpoint, and (once ``per_update`` seconds are measured)
    what fits in `CALL_SECONDS` and in the time limit's ``seconds_left``; at least 1. The
    first call (nothing measured) does 1."""
    k = min(cfg.updates_per_call, cfg.num_updates - u)
    if cfg.checkpoint_every:  # land exactly on checkpoint steps
        k = min(k, cfg.checkpoint_every - u % cfg.checkpoint_every)
    if per_update is None:
        return 1
    k = min(k, int(CALL_SECONDS / max(per_update, 1e-9)))
    if seconds_left is not None:
        k = min(k, int(max(seconds_left, 0.0) / max(per_update, 1e-9)))
    return max(k, 1)


class TrainingDiverged(RuntimeError):
    """The parameters of a seed became non-finite; the run stopped without saving them."""


def finite_seeds(params: Any, seeds: int) -> np.ndarray:
    """``[seeds]`` bools: every parameter of that seed is finite (leaves ``[S, ...]`` when
    ``seeds > 1``)."""
    import jax

    from symmrl.envs.wrappers import all_finite

    return np.asarray(jax.vmap(all_finite)(params) if seeds > 1 else all_finite(params)[None])


def train_evaluator(cfg: TrainConfig, trainer: Any):
    """The evaluation during training (`symmrl.evaluation.TrainEvaluator`), or None."""
    if not cfg.eval_every:
        return None
    from symmrl.envs import make, protocol
    from symmrl.evaluation import TrainEvaluator

    make_env = lambda cond: make(cfg.task, num_envs=cfg.eval_envs,
                                 **merge_overrides(cfg.env_overrides, cond))
    return TrainEvaluator(protocol(cfg.task), make_env, trainer.policy_fn,
                          every=cfg.eval_every, episodes=cfg.eval_episodes, seeds=cfg.seeds,
                          run=cfg.env_overrides, envs=cfg.eval_envs)


def build(cfg: TrainConfig):
    """The env and `Trainer` of a config."""
    from symmrl.envs import make
    from symmrl.ppo.train import Trainer

    check_task(cfg.task)
    env = make(cfg.task, num_envs=cfg.ppo.num_envs, **cfg.env_overrides)
    return env, Trainer(env, cfg.ppo, cfg.variant)


def run(cfg: TrainConfig, resume: str | None = None, built: tuple | None = None) -> str:
    """Trains (or continues) a run; returns its directory. ``built``: `build(cfg)`."""
    return run_status(cfg, resume, built)[0]


def run_status(cfg: TrainConfig, resume: str | None = None,
               built: tuple | None = None) -> tuple[str, str | None]:
    """`run`, returning ``(run_dir, why it stopped early or None)``.

    Raises:
      RunDirError: the run directory is in use, holds a run (new run), or its checkpoint
        cannot be used (resume); see `claim_run_dir`.
      TrainingDiverged: non-finite parameters.
    """
    from symmrl.evaluation import precompile_eval
    from symmrl.ppo import parallel, policy_io
    from symmrl.ppo.checkpoint import Checkpointer
    from symmrl.ppo.logging import RunLogger

    warnings.filterwarnings("ignore", message="Some donated buffers were not usable")
    _, trainer = built or build(cfg)
    run_dir = resume or _new_run_dir(cfg)
    mesh = parallel.make_mesh(cfg.devices or None)
    parallel.check_divisible(cfg.ppo.num_envs, mesh)
    lock, restore = claim_run_dir(run_dir, resume=bool(resume))
    stop = _StopFlag(cfg.time_limit, run_dir)
    log = ckpt = wb = None
    try:
        state = trainer.init_seeds(cfg.seed, cfg.seeds)
        ckpt = Checkpointer(os.path.join(run_dir, "checkpoints"), cfg.keep_checkpoints)
        start, overrides = 0, []
        if restore:
            state, saved = _restore(ckpt, state, run_dir)
            start = int(np.max(np.asarray(state.update)))
            if start != saved:
                raise RunDirError(f"checkpoint {saved} in {ckpt.directory} holds update "
                                  f"{start}: not a checkpoint of this run")
            stop.saved = saved
            state, overrides = _resume_overrides(cfg, state, ckpt.config(saved), run_dir, saved)
        state = parallel.shard_state(state, mesh, cfg.seeds)
        _write_atomic(os.path.join(run_dir, "config.yaml"),
                      yaml.safe_dump(to_dict(cfg), sort_keys=False))
        total = cfg.num_updates
        evaluator = train_evaluator(cfg, trainer)
        # what `--checkpoint-physics none` keeps of the env state: what survives auto-reset
        keep_info = tuple(trainer.env.persistent_info)
        if cfg.wandb_project:  # before the TensorBoard writer: W&B patches it
            from symmrl.ppo import wandb_sync
            wb = wandb_sync.start(cfg.wandb_project, run_dir, to_dict(cfg))
        log = RunLogger(run_dir, total, cfg.ppo.batch_size, cfg.seeds, start, cfg.progress,
                        extra_fields=evaluator.names if evaluator else (),
                        extra_shown=evaluator.shown if evaluator else None)
        platform = mesh.devices.flat[0].platform
        log.write(f"run dir {run_dir}: {cfg.task} / {cfg.variant}, {cfg.seeds} seed(s), "
                  f"updates {start}->{total}, {mesh.devices.size} {platform} device(s)")
        for line in overrides:
            log.write(line)
        u = start
        if u < total:
            # a `built` trainer passed again (tests, sweeps) reuses its compiled program
            compiled = trainer.__dict__.setdefault("_symmrl_compiled", {})
            key = (cfg.updates_per_call, cfg.seeds, tuple(d.id for d in mesh.devices.flat))
            step = compiled.get(key)
            if step is None:
                loop = parallel.sharded_loop(trainer, cfg.updates_per_call, mesh, state,
                                             cfg.seeds)
                cached = ("cached next time" if compile_cache.active() else
                          "the compile cache is off")
                estimate = compile_estimate(cfg.task, platform)
                log.write(f"compiling (≈{estimate} s; {cached}) ...")
                stop.busy = f"compiling (≈{estimate} s)"
                t0 = time.monotonic()
                # on a GPU the evaluation's rollouts compile meanwhile, each in a thread
                pre = (Background(evaluator.precompile, state.params, state.obs_stats)
                       if evaluator and precompile_eval(platform) else None)
                step = compiled[key] = in_thread(
                    lambda: loop.lower(state, np.int32(1)).compile())
                log.write(f"compiled in {time.monotonic() - t0:.1f} s")
                if pre is not None:
                    stop.busy = "the evaluation's compile"
                    try:
                        pre.result()
                        log.write(f"evaluation compiled ({evaluator.describe()}) in "
                                  f"{pre.seconds:.1f} s, beside the training program")
                    except Exception as e:  # the first evaluation compiles it instead
                        evaluator.forget_compiled()
                        log.write(f"warning: compiling the evaluation beside training "
                                  f"failed ({type(e).__name__}: {e}); it compiles at the "
                                  "first evaluation instead")
            log.restart_clock()  # the first call's steps/s leaves the compile out
        per_update = None
        while u < total and stop.signal is None:
            k = updates_this_call(u, cfg, per_update, stop.seconds_left())
            stop.busy = f"the current host call (at most about {CALL_SECONDS:.0f} s)"
            t0 = time.monotonic()
            state, metrics = in_thread(lambda: jax_ready(step(state, np.int32(k))))
            per_update = (time.monotonic() - t0) / k
            metrics = {key: np.asarray(v)[..., :k] for key, v in metrics.items()}
            extra, eval_s = None, 0.0
            if evaluator and (evaluator.due(u, u + k) or u == start):
                if evaluator.first:  # compiles one rollout per condition: can take minutes
                    log.write(f"evaluating at update {u + k}: {evaluator.describe()}; the "
                              "first evaluation compiles it ...")
                stop.busy = f"the evaluation ({evaluator.describe()})"
                t0 = time.monotonic()
                extra = in_thread(lambda: evaluator(state.params, state.obs_stats))
                eval_s = time.monotonic() - t0
            log.log_updates(u, metrics, extra, extra_seconds=eval_s)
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
                ckpt.save(u, state, to_dict(cfg), cfg.checkpoint_physics, keep_info)
                stop.saved = u
            if stop.reason():
                break
        why = stop.reason() if u < total else None
        if why:
            log.write(f"stopped early ({why}) at update {u}/{total}; continue with "
                      f"--resume {run_dir} (exit code {EXIT_STOPPED})")
        if ckpt.latest_step() != u:
            ckpt.save(u, state, to_dict(cfg), cfg.checkpoint_physics, keep_info)
        policy_io.save(os.path.join(run_dir, "policy"), trainer, state,
                       policy_io.policy_meta(cfg, trainer))
    finally:
        stop.restore()
        if log is not None:
            log.close()
        if wb is not None:  # after the writer's last flush
            wb.finish()
        if ckpt is not None:
            ckpt.close()
        lock.release()
    print(f"done: {run_dir}" if why is None else f"saved: {run_dir}", flush=True)
    return run_dir, why


def _write_atomic(path: str, text: str) -> None:
    """Writes ``path`` through a temporary file and a rename (never half-written)."""
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _restore(ckpt: Any, target: Any, run_dir: str) -> tuple[Any, int]:
    """The newest readable checkpoint (`Checkpointer.restore_latest`) and its step."""
    from symmrl.ppo.checkpoint import CheckpointMismatch, CheckpointUnreadable

    try:
        return ckpt.restore_latest(target, log=lambda line: print(line, flush=True))
    except CheckpointMismatch as e:
        raise RunDirError(f"{e}; --resume needs the code and settings that wrote it") from e
    except CheckpointUnreadable as e:
        raise RunDirError(f"--resume {run_dir}: {e}") from e


def _resume_overrides(cfg: TrainConfig, state: Any, saved: dict | None, run_dir: str,
                      step: int) -> tuple[Any, list[str]]:
    """Checks a resumed run's settings against those checkpoint ``step`` was trained
    with (``saved``; None for a checkpoint that stored none) and applies the
    `OVERRIDABLE` ones: ``(state, log lines)``. The overrides are also appended to
    ``RUN_DIR/overrides.yaml``.

    Raises:
      RunDirError: when another setting differs (config.yaml edited since).
    """
    import jax.numpy as jnp

    try:
        before = from_dict(TrainConfig, saved, where="the checkpoint's config") if saved else None
    except ValueError:  # written by other code: nothing to compare with
        before = None
    if before is None:  # an earlier checkpoint format: compare with config.yaml
        path = os.path.join(run_dir, "config.yaml")
        before = load_yaml_config(path) if os.path.exists(path) else cfg
    changed = resume_changes(before, cfg)
    if changed:
        diff = "; ".join(f"{k}: {_get(before, k)!r} there, {_get(cfg, k)!r} now"
                         for k in changed)
        raise RunDirError(
            f"{os.path.join(run_dir, 'config.yaml')} differs from the settings checkpoint "
            f"{step} was trained with ({diff}); a resumed run keeps its settings: undo the "
            f"edit, or start a new run (--config, another --name). On --resume only "
            f"{', '.join(RESUMABLE)} and --learning-rate may change")
    lines, update = [], int(np.max(np.asarray(state.update)))
    old, new = before.ppo.learning_rate, cfg.ppo.learning_rate
    if old != new:
        now = float(np.mean(np.asarray(state.learning_rate)))
        state = state.replace(learning_rate=jnp.full_like(state.learning_rate, new))
        lines.append(f"override: learning rate {old:g} -> {new:g} from update {update} "
                     f"(the step size was {now:g} there; the Adam moments carry over); "
                     f"recorded in {os.path.join(run_dir, 'overrides.yaml')}")
        with open(os.path.join(run_dir, "overrides.yaml"), "a") as f:
            yaml.safe_dump([{"update": update, "ppo.learning_rate": [old, new]}], f,
                           sort_keys=False)
    return state, lines


def _get(cfg: TrainConfig, key: str) -> Any:
    d = to_dict(cfg)
    for part in key.split("."):
        d = d[part]
    return d


def jax_ready(tree: Any) -> Any:
    """``tree`` once every array in it is computed."""
    import jax

    return jax.block_until_ready(tree)


def main(argv: Sequence[str] | None = None) -> int:
    """The command; bad settings print ``error: ...`` and return 2 (no traceback). Returns
    `EXIT_STOPPED` (3) when a signal or the time limit stopped the run early."""
    try:
        cfg, resume, note = _parse(argv)
        from symmrl.ppo import parallel

        compile_cache.enable(cfg.compile_cache)

        if cfg.distributed:
            parallel.initialize_distributed()
        built = build(cfg)
        parallel.check_divisible(cfg.ppo.num_envs, parallel.make_mesh(cfg.devices or None))
    except SystemExit as e:  # tyro: --help (0) or a parse / validation error (2)
        return int(e.code or 0)
    except (ValueError, KeyError, NotImplementedError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:  # Ctrl-C while building, before training started
        print("interrupted before training started", file=sys.stderr)
        return 128 + signal.SIGINT
    if note:
        print(note, flush=True)
    try:
        _, why = run_status(cfg, resume, built)
    except TrainingDiverged as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_DIVERGED
    except RunDirError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_STOPPED if why else EXIT_DONE


__all__ = [
    "PPOConfig",
    "RunDirError",
    "RunLock",
    "TrainCLI",
    "TrainConfig",
    "TrainingDiverged",
    "build",
    "check_task",
    "claim_run_dir",
    "cpu_first_run",
    "finite_seeds",
    "load_yaml_config",
    "main",
    "parse_args",
    "resume_changes",
    "run",
    "run_status",
    "updates_this_call",
]

if __name__ == "__main__":
    sys.exit(main())
