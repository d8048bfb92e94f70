#!/usr/bin/env bash
# Source this on the GPU machine (no internet): installs, from carried wheels in .whl/
# and .whl/gpu/, only the distributions the machine lacks, so its own jax/flax/optax stay
# in place.
#   source benchmarks/device_setup.sh
# .whl/gpu/ (git-ignored, like .whl/) holds exactly what the machine lacks, so that one
# carried path brings it: mujoco and mujoco-mjx 3.17.0 (cp312), tyro and its
# docstring_parser and typeguard, glfw, tensorboardX, trimesh, and brax 0.14.2 with jaxopt
# and ml_collections (benchmarks/peer_brax.py); ~18 MB (mujoco stripped of MuJoCo Studio and
# the Filament renderer, benchmarks/strip_wheel.py). Fill it with `bash
# benchmarks/gpu_wheels.sh` (pip download for cp312, then the 64 MiB check of
# benchmarks/travel_size.sh) and carry [".whl/gpu"].
set -u
mkdir -p /tmp/site
shopt -s nullglob  # either folder may be absent; unset again below
# wheels whose distribution is not importable yet (machine packages or /tmp/site from an
# earlier call on this still-warm machine): one Python call for all of them
mapfile -t missing < <(PYTHONPATH=/tmp/site python3 - .whl/*.whl .whl/gpu/*.whl <<'PY'
import importlib.metadata as m, os, sys
for w in sys.argv[1:]:
    try:
        m.version(os.path.basename(w).split("-")[0])
    except m.PackageNotFoundError:
        print(w)
PY
)
shopt -u nullglob
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site "${missing[@]}"
fi
export PYTHONPATH=/tmp/site:$PWD/src
export XLA_PYTHON_CLIENT_PREALLOCATE=false
source "$(dirname "${BASH_SOURCE[0]}")/jaxcache.sh"  # JAX's compilation cache in .jaxcache/
export PYTHONUNBUFFERED=1
python3 - <<'PY'
import importlib.metadata as m
for n in ["jax", "jaxlib", "flax", "optax", "orbax-checkpoint", "mujoco", "mujoco-mjx", "tyro", "numpy",
          "brax"]:
    try:
        print(f"{n}=={m.version(n)}", end="  ")
    except m.PackageNotFoundError:
        print(f"{n}: MISSING", end="  ")
print()
PY
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
