#!/usr/bin/env bash
# Every GPU figure of the project in one device call that ends within BUDGET seconds
# (default 570): nets, evaluations, env throughput, training throughput, then stand_turn
# training of ppo / aug / eqic (or VARIANTS) sharing what time is left; stages run in
# this file's order, whatever the order in STAGES. Each stage writes $OUT/<stage>.txt as it
# finishes, so a call cut short still returns the stages done.
#   source benchmarks/device_setup.sh && bash benchmarks/gpu_session.sh
# Give the device call a timeout of at least BUDGET + 60 s: the setup (wheels) comes
# first, and a run's --time-limit is checked between host calls, after its compile.
# TRAIN_MIN (default 60): skip training when fewer seconds per variant are left.
# STAGES (default "nets env env_matrix train_throughput train"): which stages to run; also
# "env_support", "train_throughput_support" (solver_contacts=support), "env_ls"
# (line-search steps), "env_cg" (CG solver), "env_armature" and
# "train_throughput_armature" (rotor inertia with one Newton iteration), "env_fast",
# "env_fast_sizes" and "train_throughput_fast" (CG 1 iteration, armature, support contacts), "train_breakdown"
# (train_throughput with acting vs learning) and "env_triton"
# (XLA's Triton GEMM for every matmul, the MJX docs' +30 % tip), "env_door" (the door
# task vs its bare physics, then stand_turn on the same card), "env_tasks" (door, slope,
# dribble and float32 physics matmuls vs stand_turn, one process), "env_f32" (only the
# float32 matmuls vs stand_turn's default), "eval" (the paper's
# protocol, `symmrl.eval`, on each run folder in EVAL_RUNS, e.g. "docs/runs/s10_ref_ppo
# docs/runs/s10_ref_aug": $OUT/eval_paper_NAME.json each), "peer_brax" (issue 18's peer
# benchmark, PEER_STEPS env steps per trainer, default 4e7; needs .whl/gpu). TRAIN_ENV (e.g.
# "solver_contacts=support"): task overrides for new training runs. TOTAL_STEPS (default
# 2e9, i.e. time-limited): the same step budget for every variant. TRAIN_FLAGS: extra
# flags for symmrl.train (e.g. "--aug-weight-norm"). Training runs
# live in RUNS (default /tmp/runs_gpu, outside the carried tree), so a second call with
# STAGES=train on a still-warm machine continues them (--resume) instead of restarting.
set -u
out=${OUT:-.}
budget=${BUDGET:-570}
t0=$(date +%s)
left() { echo $(( budget - ($(date +%s) - t0) )); }
stages=" ${STAGES:-nets env env_matrix train_throughput train} "
want() { [[ "$stages" == *" $1 "* ]]; }
stage() {  # stage NAME CAP COMMAND...: if STAGES wants NAME, `capped` it
  want "$1" || return 0
  capped "$@"
}
capped() {  # capped NAME CAP COMMAND...: run with timeout min(CAP, time left), into NAME.txt
  local name=$1 cap=$2; shift 2
  local t=$(left); [ "$t" -gt "$cap" ] && t=$cap
  [ "$t" -le 10 ] && { echo "skip $name: no time left"; return; }
  echo "== $name (cap ${t}s) $(date -u +%H:%M:%S)"
  timeout "$t" "$@" 2>&1 | tee "$out/$name.txt"
}
# matmul precision: nets always true float32 (its equivariance check); the rest use the
# caller's JAX_DEFAULT_MATMUL_PRECISION (unset: JAX's default, TF32 on H100).
stage nets 90 env JAX_DEFAULT_MATMUL_PRECISION=highest python3 benchmarks/nets.py --repeats 5
# the paper's protocol (2000 envs x 10 episodes per turn): ~90 s per turn with its compile
# on an H200 (session 9), so a cap of 200 s per run
if want eval; then
  for r in ${EVAL_RUNS:-}; do
    capped "eval_$(basename "$r")" 200 python3 -m symmrl.eval --run "$r" \
      --out "$out/eval_paper_$(basename "$r").json"
  done
fi
stage env 180 python3 benchmarks/env_throughput.py --num-envs 8192 4096 16384 --steps 50 --reps 2
stage env_door 360 bash -c "python3 benchmarks/env_throughput.py --task door --num-envs 8192 4096 \
  16384 --steps 50 --reps 2 && python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2"
# every task at 8192 envs against stand_turn on the same card, and the physics step at
# full float32 matmul precision (TF32 off; issue 20's item 5): "vs base" is the ratio
stage env_tasks 420 python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2 \
  --compare matmul_precision=float32 task=door task=slope task=dribble
# the float32 physics matmuls alone (env_tasks without the other tasks)
stage env_f32 420 python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2 \
  --compare matmul_precision=float32
# solver settings at 8192 envs, one process, ratios to the reference settings ("base").
# solver_iterations=1 is measured for the record only: it chatters at rest (MJCF README).
stage env_matrix 220 python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2 \
  --compare solver_iterations=1 solver_contacts=support \
  "solver_contacts=support solver_iterations=1"
# line-search steps: under vmap MJX runs all ls_iterations (a scan of lax.cond whose
# both branches run), though on the CPU ls 2 gives the same trajectory as ls 4
stage env_ls 170 python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2 \
  --compare ls_iterations=2 ls_iterations=1 "solver_contacts=support ls_iterations=2"
# conjugate gradient (no Cholesky per iteration); 4 CG iterations settle at rest on the CPU
stage env_cg 170 python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2 \
  --compare "solver=CG solver_iterations=4" "solver=CG solver_iterations=3" \
  "solver_contacts=support solver=CG solver_iterations=4"
# rotor inertia (armature 0.005) lets one Newton iteration settle on the CPU: the fast
# settings with it, and their training throughput
stage env_armature 170 python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2 \
  --compare "armature=0.005 solver_iterations=1" \
  "armature=0.005 solver_iterations=1 solver_contacts=support"
# CG with 1-2 iterations and rotor inertia: on the CPU (benchmarks/physics_transfer.py)
# they come to rest and keep a trained policy's behaviour; Newton 1 changes the rise
fast="solver=CG solver_iterations=1 armature=0.005"
stage env_fast 200 python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2 \
  --compare "$fast solver_contacts=support" "solver=CG solver_iterations=2 armature=0.005 \
solver_contacts=support" "$fast"
stage env_fast_sizes 200 python3 benchmarks/env_throughput.py --num-envs 8192 4096 16384 \
  --steps 50 --reps 2 --override $fast solver_contacts=support
stage train_throughput_fast 330 python3 benchmarks/train_throughput.py --num-envs 8192 \
  --updates 10 --reps 3 --override $fast solver_contacts=support
stage train_throughput_armature 330 python3 benchmarks/train_throughput.py --num-envs 8192 \
  --updates 10 --reps 3 --override armature=0.005 solver_iterations=1 solver_contacts=support
# the opt-in 6-contact solver at the three sizes, and training on it
stage env_support 150 python3 benchmarks/env_throughput.py --num-envs 8192 4096 16384 \
  --steps 50 --reps 2 --override solver_contacts=support
stage train_throughput_support 200 python3 benchmarks/train_throughput.py --num-envs 8192 \
  --updates 10 --reps 3 --override solver_contacts=support
stage env_triton 70 env XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_triton_gemm_any=true" \
  python3 benchmarks/env_throughput.py --num-envs 8192 --steps 50 --reps 2
# ~75 s compile per variant on an H100 (2026-12-13): raw env + 3 variants need ~330 s.
# --updates 10 = the training's --updates-per-call: its programs land in the compile
# cache, and the training stage (same machine) loads them instead of compiling.
stage train_throughput 330 python3 benchmarks/train_throughput.py --num-envs 8192 --updates 10 --reps 3
# --breakdown also times each variant's rollouts alone (~25 s more per variant): acting vs
# learning in the update's cost (H100, 22:13 UTC: acting <= 0.005 of 0.25-0.45 µs/step)
stage train_breakdown 400 python3 benchmarks/train_throughput.py --num-envs 8192 --updates 10 \
  --reps 3 --breakdown
stage peer_brax 560 python3 benchmarks/peer_brax.py --steps "${PEER_STEPS:-40000000}" \
  --out "$out/peer_brax.json"
read -ra variants <<< "${VARIANTS:-ppo aug eqic}"
per=$(( ($(left) - 20) / ${#variants[@]} ))
if want train && [ "$per" -ge "${TRAIN_MIN:-60}" ]; then
  echo "== training, ${per}s per variant $(date -u +%H:%M:%S)"
  RUNS=${RUNS:-/tmp/runs_gpu} VARIANTS="${variants[*]}" TRAIN_ENV=${TRAIN_ENV:-} TIME_LIMIT=$per RUN_TIMEOUT=$((per + 15)) bash benchmarks/gpu_train_compare.sh stand_turn \
    "${TOTAL_STEPS:-2000000000}" --updates-per-call 10 ${TRAIN_FLAGS:-}
elif want train; then
  echo "skip training: ${per}s per variant left"
fi
declare -F pack_jaxcache >/dev/null && pack_jaxcache  # jaxcache.sh's, via device_setup.sh
echo "done in $(( $(date +%s) - t0 ))s"
