"""Typed PPO and training configuration: frozen dataclasses whose field docs become ``--help``.

`PPOConfig` holds the algorithm's hyperparameters (the reference's rsl_rl values for
stand turning are the defaults); `TrainConfig` adds the run: task, variant, budget,
seeds, output. `Variant` names the three methods of the paper and rsl_rl's mirror loss,
and `VARIANTS` maps each to the switches of the one algorithm (which networks; whether
minibatches are augmented with their mirror images; whether the mirror loss is added).

YAML presets (``configs/*.yaml``) are partial overrides: `from_dict` builds a config from
nested dicts with `symmrl.config.replace_checked`, rejecting unknown keys and wrong
types, naming the allowed ones.
"""

from __future__ import annotations

import dataclasses
import os
import typing
from typing import Annotated, Any, Literal, NamedTuple

import tyro

from symmrl import compile_cache as _compile_cache
from symmrl.config import check_fields, merge_overrides, replace_checked

Variant = Literal["ppo", "aug", "eqic", "mirror"]
LRSchedule = Literal["fixed", "adaptive"]
Activation = Literal["elu", "relu", "tanh", "silu"]
PermutationMode = Literal["update", "epoch"]
StdParam = Literal["log", "raw"]
WeightInit = Literal["lecun", "torch"]
AugMode = Literal["minibatch", "reference"]
CheckpointPhysics = Literal["integration", "full", "none"]


class VariantSpec(NamedTuple):
    """The switches that make a variant: network kind, minibatch augmentation and the
    mirror loss (`symmrl.ppo.losses.mirror_loss`, weighted by `PPOConfig.mirror_loss_coef`)."""

    nets: str
    augment: bool
    mirror_loss: bool = False


VARIANTS: dict[str, VariantSpec] = {
    "ppo": VariantSpec(nets="mlp", augment=False),
    "aug": VariantSpec(nets="mlp", augment=True),
    "eqic": VariantSpec(nets="equivariant", augment=False),
    "mirror": VariantSpec(nets="mlp", augment=False, mirror_loss=True),
}


def variant_spec(variant: str) -> VariantSpec:
    """Looks a variant up, with an error that names the allowed ones."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; choose one of: {', '.join(VARIANTS)}")
    return VARIANTS[variant]


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters (defaults: the reference's stand-turning values, SymmLoco)."""

    num_envs: int = 8192
    """Parallel environments per seed."""
    num_steps: int = 24
    """Rollout length T per env and update."""
    num_epochs: int = 5
    """Passes over the rollout buffer per update."""
    num_minibatches: int = 4
    """Minibatches per epoch; num_envs * num_steps must be divisible by it."""
    permutation: PermutationMode = "update"
    """Shuffle once per update and reuse it in every epoch (reference), or once per epoch."""
    learning_rate: float = 1e-4
    """Adam step size (initial value when the schedule is adaptive)."""
    lr_schedule: LRSchedule = "fixed"
    """'fixed' (reference) or 'adaptive' (rsl_rl's KL rule: /1.5 or x1.5 per minibatch)."""
    desired_kl: float = 0.005
    """Target KL for the adaptive schedule (unused when fixed)."""
    clip_eps: float = 0.2
    """PPO ratio clip, also used for the clipped value loss."""
    dual_clip: float | None = 3.0
    """Dual-clip PPO: a sample with advantage A < 0 adds at most dual_clip*|A| to the
    surrogate (null: off, as the reference). Keeps aug stable: its mirrored samples can have
    huge ratios pi(g.a|g.s) / pi_old(g.a|g.s)."""
    aug_weight_max: float | None = 1.0
    """aug only: each mirrored sample's surrogate is weighted by its behaviour correction
    pi_old(g.a|g.s) / pi_old(a|s), truncated at this (decoupled PPO; null: weight 1). An
    asymmetric policy puts g.a far in the tail of pi_old(.|g.s); unweighted, those
    samples dominate the gradient."""
    aug_mode: AugMode = "minibatch"
    """aug only: 'minibatch' (each minibatch holds its mirror images, evaluated by the
    rollout policy: pi_old(g.a|g.s), V_old(g.s), weighted by aug_weight_max) or 'reference'
    (as the reference's ppo_augment.py: mirrored copies whose old log-prob, value,
    advantage and return are copied from the original sample, weight 1)."""
    aug_weight_norm: bool = False
    """aug only: self-normalise the weighted surrogate over the minibatch's copies
    (sum w*term / sum w). Off: mean over all copies, so discounted mirrored samples dilute
    the policy gradient next to the entropy bonus (measured: half ppo's gradient norm)."""
    mirror_loss_coef: float = 0.1
    """mirror only: weight of the mirror loss mean((mu(g.s) - stop_grad(g.mu(s)))^2) on the
    action means, added to each minibatch's PPO loss (rsl_rl's symmetry extension,
    mirror_loss_coeff; its default 0.0 turns the term off, 0.1 is Isaac Lab's G1 symmetry
    preset). 0: exactly ppo."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    value_coef: float = 1.0
    """Weight of the value loss."""
    clip_value_loss: bool = True
    """Use the clipped value loss max((V-R)^2, (V_old + clip(V-V_old) - R)^2)."""
    entropy_coef: float = 0.01
    """Weight of the entropy bonus."""
    max_grad_global_norm: float = 1.0
    """Clip the gradient to this global L2 norm (over all parameters together)."""
    adam_eps: float = 1e-8
    """Adam epsilon."""
    actor_hidden: tuple[int, ...] = (512, 256, 128)
    """Actor hidden layer widths."""
    critic_hidden: tuple[int, ...] = (512, 256, 128)
    """Critic hidden layer widths."""
    adaptation_hidden: tuple[int, ...] = ()
    """Hidden widths of the actor's adaptation module: an MLP of the actor observation (the
    history) whose output, with the representation the task declares (dribble: its 6
    privileged velocities), the actor reads along with the observation; trained end to
    end, equivariant in eqic (the reference's dribbling actor: [256, 128]). Empty: none."""
    activation: Activation = "elu"
    """Hidden activation."""
    init_std: float = 1.0
    """Initial policy standard deviation (state independent)."""
    std_param: StdParam = "log"
    """The std's parameter: 'log' (log sigma) or 'raw' (sigma itself, clamped >= 1e-3, as
    rsl_rl and the reference; under Adam it anneals 1/sigma times faster below sigma = 1)."""
    weight_init: WeightInit = "lecun"
    """Initial weights of every layer: 'lecun' (flax's default: lecun-normal kernels, zero
    biases) or 'torch' (PyTorch's nn.Linear default, as the reference: kernels and biases
    uniform in +-1/sqrt(fan_in); initial action means vary about 6x less across states)."""
    actor_out_scale: float = 1.0
    """Multiplies the initial kernel of the actor's output layer (e.g. 0.01: near-zero
    initial action means)."""
    normalize_obs: bool = True
    """Normalise actor and critic observations with running (mirror-symmetric) statistics,
    clipped to +-obs_clip; false: the raw observations, unclipped (as the reference)."""
    obs_clip: float = 10.0
    """Clip normalised observations to +-obs_clip (unused when normalize_obs is false)."""
    random_episode_start: bool = True
    """Start training with random elapsed episode steps, so time-limit resets are spread out."""

    def __post_init__(self):
        check_fields(self)  # types: e.g. num_envs=True is refused, not 1 env
        for name in ("num_envs", "num_steps", "num_epochs", "num_minibatches"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        batch = self.num_envs * self.num_steps
        if batch % self.num_minibatches:
            raise ValueError(
                f"num_envs * num_steps = {self.num_envs} * {self.num_steps} = {batch} is not "
                f"divisible by num_minibatches = {self.num_minibatches}"
            )
        for name in ("learning_rate", "desired_kl", "max_grad_global_norm", "init_std",
                     "obs_clip", "adam_eps", "actor_out_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.aug_weight_max is not None and not self.aug_weight_max > 0.0:
            raise ValueError(f"aug_weight_max must be > 0 or null (off), got "
                             f"{self.aug_weight_max!r}")
        if self.dual_clip is not None and not self.dual_clip > 1.0:
            raise ValueError(f"dual_clip must be > 1 or null (off), got {self.dual_clip!r}")
        for name in ("clip_eps", "value_coef", "entropy_coef", "mirror_loss_coef"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")
        for name in ("actor_hidden", "critic_hidden"):
            h = tuple(getattr(self, name))
            if not h or any((not isinstance(w, int)) or w < 1 for w in h):
                raise ValueError(f"{name} must be a non-empty list of positive ints, got {h}")
            object.__setattr__(self, name, h)
        h = tuple(self.adaptation_hidden)
        if any((not isinstance(w, int)) or w < 1 for w in h):
            raise ValueError(f"adaptation_hidden must be a list of positive ints (empty: no "
                             f"adaptation module), got {h}")
        object.__setattr__(self, "adaptation_hidden", h)
        _check_choice("lr_schedule", self.lr_schedule, LRSchedule)
        _check_choice("activation", self.activation, Activation)
        _check_choice("permutation", self.permutation, PermutationMode)
        _check_choice("std_param", self.std_param, StdParam)
        _check_choice("weight_init", self.weight_init, WeightInit)
        _check_choice("aug_mode", self.aug_mode, AugMode)

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run: task, variant, budget, seeds, output and the PPO settings."""

    task: str = "stand_turn"
    """Registered task name (see --help for the list)."""
    variant: Variant = "eqic"
    """ppo: MLP actor-critic; aug: MLPs + mirrored minibatches; eqic: equivariant actor,
    invariant critic; mirror: MLPs + rsl_rl's mirror loss (--mirror-loss-coef)."""
    total_steps: int = 8192 * 24 * 30000
    """Environment steps per seed (rounded down to whole updates)."""
    seed: int = 13
    """Base random seed; seed i of --seeds uses seed + i."""
    seeds: int = 1
    """Independent seeds trained together (vmap over the whole train state)."""
    devices: int = 0
    """Devices to split the env batch over (JAX Mesh + NamedSharding); 0: all devices."""
    distributed: bool = False
    """Multi-host: call jax.distributed.initialize() first (coordinator from the environment)."""
    updates_per_call: int = 10
    """At most this many PPO updates per jitted host call (fewer where a call would take
    over 10 s, so signals are answered soon); logging happens between calls."""
    checkpoint_every: int = 500
    """Save a checkpoint every this many updates (and always at the end); 0: only at the end."""
    keep_checkpoints: int = 3
    """How many recent checkpoints to keep."""
    checkpoint_physics: CheckpointPhysics = "integration"
    """What a checkpoint keeps of the envs' physics: integration (MuJoCo's integration
    state, e.g. 20 MB for 8192 stand_turn envs, and the run resumes bit for bit), full
    (every mjx.Data field, 12x larger) or none (no env state but its persistent info,
    DR draws and curricula: on resume every env starts a new episode; door, 8192 envs:
    3.6 MB instead of 48 MB)."""
    time_limit: float = 0.0
    """Wall-clock seconds after which training stops early, saving a checkpoint and the
    policy (--resume continues to total_steps); 0: no limit. SIGTERM / Ctrl-C do the same."""
    out: str = "runs"
    """Parent directory of run directories."""
    name: str = ""
    """Run directory name under --out, a relative path without '..' (default:
    <task>-<variant>-s<seed>-<time>)."""
    progress: bool = True
    """Show a progress bar."""
    compile_cache: str = _compile_cache.DEFAULT
    """JAX persistent compilation cache directory ('' = off): a rerun or --resume of the same program loads its compiled XLA code instead of compiling again."""
    wandb_project: str = ""
    """Also log to this Weights & Biases project (pip install 'symmrl[wandb]'): the
    TensorBoard scalars synced, the config, the run named after its directory;
    WANDB_MODE=offline needs no account. '' = off."""
    eval_every: int = 0
    """Evaluate the task's protocol every this many updates during training (also after
    the first host call), logged as eval/<condition>/<metric> in metrics.csv and
    TensorBoard; 0: off."""
    eval_envs: int = 512
    """Envs per condition of the evaluation during training."""
    eval_episodes: int = 1
    """Counted episodes per env of the evaluation during training (none discarded)."""
    ppo: PPOConfig = dataclasses.field(default_factory=PPOConfig)
    """PPO hyperparameters."""
    env: Annotated[tuple[tuple[str, Any], ...], tyro.conf.Suppress] = ()
    """Task overrides passed to symmrl.envs.make (YAML 'env:' section)."""

    def __post_init__(self):
        if isinstance(self.env, dict):
            object.__setattr__(self, "env", tuple(sorted(self.env.items())))
        check_fields(self, skip=("env",))  # types: e.g. checkpoint_every=2.5 is refused
        _check_choice("variant", self.variant, Variant)
        _check_choice("checkpoint_physics", self.checkpoint_physics, CheckpointPhysics)
        for name in ("total_steps", "seeds", "updates_per_call", "keep_checkpoints"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        for name in ("eval_envs", "eval_episodes"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not isinstance(self.eval_every, int) or self.eval_every < 0:
            raise ValueError(f"eval_every must be >= 0 (0: off), got {self.eval_every!r}")
        if not isinstance(self.devices, int) or self.devices < 0:
            raise ValueError(f"devices must be >= 0 (0: all local devices), got {self.devices!r}")
        if not self.time_limit >= 0:
            raise ValueError(f"time_limit must be >= 0 seconds (0: none), got {self.time_limit!r}")
        if self.checkpoint_every < 0:
            raise ValueError(f"checkpoint_every must be >= 0, got {self.checkpoint_every}")
        if os.path.isabs(self.name) or ".." in self.name.replace("\\", "/").split("/"):
            raise ValueError(f"name must be a relative path under --out without '..', got "
                             f"{self.name!r}; --out picks the parent directory")
        taken = sorted({"num_envs", "randomize"} & {k for k, _ in self.env})
        if taken:
            raise ValueError(f"env: {', '.join(taken)} is not a task setting (the batch is "
                             "ppo.num_envs, --num-envs)")
        if self.total_steps < self.ppo.batch_size:
            raise ValueError(
                f"total_steps = {self.total_steps} is less than one update "
                f"(num_envs * num_steps = {self.ppo.batch_size})"
            )

    @property
    def env_overrides(self) -> dict[str, Any]:
        return dict(self.env)

    @property
    def num_updates(self) -> int:
        return self.total_steps // self.ppo.batch_size


def _check_choice(name: str, value: Any, literal: Any) -> None:
    allowed = typing.get_args(literal)
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}; choose one of: {', '.join(map(str, allowed))}")


# --------------------------------------------------------------------------- dict / YAML


def from_dict(cls: type, data: dict[str, Any], base: Any = None, where: str = "config") -> Any:
    """Builds ``cls`` from a (nested, partial) dict on top of ``base`` (default: defaults),
    with `symmrl.config.replace_checked` (the one override mechanism); ``env`` (task
    overrides, checked when the task is built) is merged into the base's.

    Raises:
      ValueError: on an unknown key or a value of the wrong type, naming the allowed ones.
    """
    base = cls() if base is None else base
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a mapping, got {type(data).__name__}")
    data = dict(data)
    env = data.pop("env", None)
    out = replace_checked(base, data, where=where)
    if env is not None:
        if not isinstance(env, dict):
            raise ValueError(f"{where}.env must be a mapping of task overrides")
        out = dataclasses.replace(out, env=merge_overrides(dict(out.env), env))
    return out


def to_dict(cfg: Any) -> dict[str, Any]:
    """The inverse of `from_dict` (plain types, for YAML)."""
    out = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = to_dict(v)
        elif f.name == "env":
            out[f.name] = {k: _plain(x) for k, x in v}
        else:
            out[f.name] = _plain(v)
    return out


def _plain(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v
