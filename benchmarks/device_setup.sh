#!/usr/bin/env bash
# Source this on the GPU machine (no internet): installs, from carried wheels in .whl/,
# only the distributions the machine lacks, so its own jax/flax/optax stay in place.
#   source benchmarks/device_setup.sh
set -u
mkdir -p /tmp/site
missing=()
for w in .whl/*.whl; do
  name=$(basename "$w" | cut -d- -f1)
  if ! python3 -c "import importlib.metadata as m, sys; m.version(sys.argv[1])" "$name" 2>/dev/null; then
    missing+=("$w")
  fi
done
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
