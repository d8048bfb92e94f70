#!/usr/bin/env bash
# Train ppo, aug and eqic on one task with the same budget and seed, one after another,
# then pack each run's config, metrics and final policy (no checkpoints) for download.
#   bash benchmarks/gpu_train_compare.sh TASK TOTAL_STEPS [extra train flags...]
# TIME_LIMIT (seconds, default none) stops each run early via --time-limit (policy still
# saved); RUN_TIMEOUT (seconds) is a hard cap. metrics.csv is flushed every call.
# Results: $OUT/runs.tgz (or ./runs.tgz), and the runs' stdout in $OUT/train_*.log.
set -u
task=${1:-stand_turn}; steps=${2:-50000000}; shift 2 || true
out=${OUT:-.}
mkdir -p runs_gpu
for v in ppo aug eqic; do
  ${RUN_TIMEOUT:+timeout $RUN_TIMEOUT} python3 -m symmrl.train --task "$task" --variant "$v" --config "configs/$task.yaml" \
    --total-steps "$steps" --out runs_gpu --name "$task-$v" --no-progress \
    --checkpoint-every 0 ${TIME_LIMIT:+--time-limit $TIME_LIMIT} "$@" 2>&1 | tee "$out/train_$v.log" | grep -v "^\s*$" | tail -n 3
done
tar czf "$out/runs.tgz" --exclude=checkpoints runs_gpu
ls -la "$out"
