#!/usr/bin/env bash
# Train ppo, aug and eqic on one task with the same budget and seed, one after another,
# then pack each run's config, metrics and final policy (no checkpoints) for download.
#   bash benchmarks/gpu_train_compare.sh TASK TOTAL_STEPS [extra train flags...]
# TIME_LIMIT (seconds, default none) stops each run early via --time-limit (policy and
# checkpoint still saved); RUN_TIMEOUT (seconds) is a hard cap. metrics.csv is flushed
# every call. RUNS (default runs_gpu) is where runs live: a run already there is
# continued with --resume, so a second device call on a still-warm machine (RUNS outside
# the carried tree, e.g. /tmp/runs_gpu) extends the first call's runs. TRAIN_ENV
# ("KEY=VALUE ..."): task overrides for new runs (train --env); resumed runs keep theirs.
# VARIANTS (default "ppo aug eqic"; mirror is the fourth): which variants, in order.
# Results: $OUT/runs.tgz (or ./runs.tgz; rewritten after each run), and the runs' stdout
# in $OUT/train_*.log.
set -u
task=${1:-stand_turn}; steps=${2:-50000000}; shift 2 || true
out=${OUT:-.}
runs=${RUNS:-runs_gpu}
mkdir -p "$runs"
for v in ${VARIANTS:-ppo aug eqic}; do
  dir="$runs/$task-$v"
  if [ -f "$dir/config.yaml" ]; then
    args=(--resume "$dir")
  else
    args=(--task "$task" --variant "$v" --config "configs/$task.yaml" --out "$runs"
          --name "$task-$v" --no-progress --checkpoint-every 0)
    [ -n "${TRAIN_ENV:-}" ] && args+=(--env $TRAIN_ENV)
  fi
  ${RUN_TIMEOUT:+timeout $RUN_TIMEOUT} python3 -m symmrl.train "${args[@]}" \
    --total-steps "$steps" ${TIME_LIMIT:+--time-limit $TIME_LIMIT} "$@" 2>&1 \
    | tee -a "$out/train_$v.log" | grep -v "^\s*$" | tail -n 3
  # packed after every run: a device call cut short still returns the finished ones
  tar czf "$out/runs.tgz" --exclude=checkpoints -C "$(dirname "$runs")" "$(basename "$runs")"
done
ls -la "$out"
