#!/usr/bin/env bash
# The bytes a device call sends: tracked and untracked-not-ignored files of this checkout
# plus the carried paths given as arguments, against the tool's 64 MiB limit.
#   bash benchmarks/travel_size.sh .whl/mujoco-*.whl .whl/mujoco_mjx-*.whl ...
set -eu
cd "$(git rev-parse --show-toplevel)"
tree=$(git ls-files -co --exclude-standard -z | xargs -0 -r du -cb 2>/dev/null | tail -n 1 | cut -f1)
carry=0; [ $# -gt 0 ] && carry=$(du -cb "$@" | tail -n 1 | cut -f1)
limit=$((64 * 1024 * 1024))
total=$((tree + carry))
printf "tree %d MB + carried %d MB = %d MB of %d MB (%s)\n" $((tree / 1000000)) \
  $((carry / 1000000)) $((total / 1000000)) $((limit / 1000000)) \
  "$([ "$total" -le "$limit" ] && echo fits || echo TOO LARGE)"
[ "$total" -le "$limit" ]
