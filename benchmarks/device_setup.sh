#!/usr/bin/env bash
# Source this on the GPU machine (no internet): installs, from carried wheels in .whl/,
# only the distributions the machine lacks, so its own jax/flax/optax stay in place.
#   source benchmarks/device_setup.sh
set -u
mkdir -p /tmp/site
# wheels whose distribution is not importable yet (machine packages or /tmp/site from an
# earlier call on this still-warm machine): one Python call for all of them
mapfile -t missing < <(PYTHONPATH=/tmp/site python3 - .whl/*.whl <<'PY'
import importlib.metadata as m, os, sys
for w in sys.argv[1:]:
    try:
        m.version(os.path.basename(w).split("-")[0])
    except m.PackageNotFoundError:
        print(w)
PY
)
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site "${missing[@]}"
fi
export PYTHONPATH=/tmp/site:$PWD/src
export XLA_PYTHON_CLIENT_PREALLOCATE=false
export PYTHONUNBUFFERED=1
python3 - <<'PY'
import importlib.metadata as m
for n in ["jax", "jaxlib", "flax", "optax", "orbax-checkpoint", "mujoco", "mujoco-mjx", "tyro", "numpy"]:
    try:
        print(f"{n}=={m.version(n)}", end="  ")
    except m.PackageNotFoundError:
        print(f"{n}: MISSING", end="  ")
print()
PY
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
