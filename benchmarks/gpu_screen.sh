#!/usr/bin/env bash
# Screen training-recipe changes side by side on one GPU: every line of a screen file
# ("NAME | train flags") is one symmrl.train process, all started together, so their
# compiles overlap and the GPU interleaves their programs. Prints the table of
# benchmarks/screen_table.py every PRINT_EVERY s (default 60) and when a run ends; packs
# each run's config, metrics and policy (no checkpoints) into $OUT/screen.tgz after every
# run ends.
#   source benchmarks/device_setup.sh
#   TIME_LIMIT=450 bash benchmarks/gpu_screen.sh benchmarks/screens/FILE.txt
# TIME_LIMIT: each run's --time-limit (it saves, and a second call on a still-warm machine
# resumes it up to its --total-steps). RUNS (default /tmp/runs_screen): outside the carried
# tree, so a later call on the same machine finds the runs. PACK_CHECKPOINTS=1 also packs
# each run's checkpoints into $OUT/ckpt_NAME.tgz, so that the run can resume on a fresh
# machine: unpack it into the run folder from screen.tgz, carry that folder and point RUNS
# at its parent (the archive comes in 15 MiB parts, ckpt_NAME.tgz.part-aa, -ab, ...:
# `cat ckpt_NAME.tgz.part-* | tar xzf - -C RUN_DIR`). A file comes back only up to 16 MiB:
# with the default
# `--checkpoint-physics integration` one 8192-env stand_turn checkpoint is ~20 MB before
# compression (door: 48 MB), so keep `--keep-checkpoints 1` and check `ls -l $OUT`. To
# carry a checkpoint back in, next to .whl/gpu (18 MB, mujoco stripped) and the tree
# (24 MB) within a call's 64 MiB, use `--checkpoint-physics none` (door: 3.6 MB eqic,
# 5.9 MB ppo; stand_turn 4.3 and 7.2 MB; the envs restart their episodes on resume, as
# rsl_rl's checkpoints, which keep only model and optimiser). EVAL=1: after the runs end,
# `symmrl.eval` (the paper's protocol on a
# GPU) for every run whose train exited 0 and has no eval.json yet. Each run's exit status
# is written to RUNS/NAME/exit_code.
# FROM="NAME=docs/runs/DIR ...": a run NAME not yet under RUNS starts from the committed
# run DIR (its config.yaml, metrics.csv and newest checkpoint_*.tgz, a learner-only
# checkpoint; docs/runs/README.md) and resumes from there.
# With device_setup.sh sourced, every packing also brings JAX's compilation cache back as
# $OUT/jaxcache.tgz when it has new entries (benchmarks/jaxcache.sh says how to carry it).
set -u
file=$1
out=${OUT:-.}
runs=${RUNS:-/tmp/runs_screen}
mkdir -p "$runs"
pack() {
  tar czf "$out/screen.tgz" --exclude=checkpoints -C "$(dirname "$runs")" "$(basename "$runs")"
  declare -F pack_jaxcache >/dev/null && pack_jaxcache  # jaxcache.sh's, via device_setup.sh
  [ "${PACK_CHECKPOINTS:-0}" = 1 ] || return 0
  for d in "${dirs[@]}"; do  # again only after a new checkpoint (it renames into the dir)
    f="$out/ckpt_$(basename "$d").tgz"
    [ -d "$d/checkpoints" ] && [ ! "$f.part-aa" -nt "$d/checkpoints" ] || continue
    # in parts of 15 MiB: a file over 16 MiB does not come back (door, 8192 envs: over)
    rm -f "$f".part-*
    tar czf - -C "$d" checkpoints | split -b 15M - "$f.part-"
  done
  return 0
}
pids=(); dirs=()
while IFS= read -r line; do
  [[ -z "${line// }" || "$line" == \#* ]] && continue
  name=$(echo "${line%%|*}" | xargs); flags=${line#*|}
  dir="$runs/$name"
  for pair in ${FROM:-}; do  # NAME=docs/runs/DIR: start NAME from that committed run
    src=${pair#*=}
    if [ "${pair%%=*}" = "$name" ] && [ ! -d "$dir/checkpoints" ]; then
      ckpt=$(ls "$src"/checkpoint_*.tgz 2>/dev/null | tail -n 1)
      [ -n "$ckpt" ] || { echo "FROM $pair: no checkpoint_*.tgz in $src"; exit 2; }
      mkdir -p "$dir" && cp "$src/config.yaml" "$src/metrics.csv" "$dir/" \
        && tar xzf "$ckpt" -C "$dir" && echo "== $name: from $ckpt"
    fi
  done
  if [ -f "$dir/config.yaml" ] && [ -d "$dir/checkpoints" ]; then
    args=(--resume "$dir")
    # resume takes the step budget from the flags (the rest comes from the run's config)
    steps=$(echo "$flags" | grep -oE -- "--total-steps [0-9_e.]+" || true)
    args+=($steps)
  else
    rm -rf "$dir"
    args=(--out "$runs" --name "$name" --no-progress --checkpoint-every 100 $flags)
  fi
  echo "== $name: ${args[*]}"
  ( python3 -m symmrl.train "${args[@]}" ${TIME_LIMIT:+--time-limit $TIME_LIMIT} \
      > "$out/screen_$name.log" 2>&1; echo $? > "$dir.exit_code" ) &
  pids+=($!); dirs+=("$dir")
done < "$file"
t0=$(date +%s)
while :; do
  alive=0; for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=$((alive + 1)); done
  echo "-- $(date -u +%H:%M:%S), $(( $(date +%s) - t0 ))s, ${alive} running"
  python3 benchmarks/screen_table.py "$runs"
  pack
  [ "$alive" -eq 0 ] && break
  # wait up to PRINT_EVERY s, but wake as soon as the last run ends: its packing must not
  # wait out a long print interval (session 10 lost its last packing to that)
  for _ in $(seq "${PRINT_EVERY:-60}"); do
    sleep 1; any=0; for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && any=1; done
    [ "$any" -eq 0 ] && break
  done
done
for d in "${dirs[@]}"; do [ -f "$d.exit_code" ] && mv "$d.exit_code" "$d/exit_code"; done
if [ "${EVAL:-0}" = 1 ]; then
  for d in "${dirs[@]}"; do
    if [ "$(cat "$d/exit_code" 2>/dev/null)" = 0 ] && [ ! -f "$d/eval.json" ]; then
      echo "== eval $(basename "$d")"; python3 -m symmrl.eval --run "$d" 2>&1 | tail -n 30
      pack
    fi
  done
fi
for n in "$out"/screen_*.log; do echo "== $n"; grep -v "^\s*$" "$n" | tail -n 2; done
nvidia-smi --query-gpu=name --format=csv,noheader
