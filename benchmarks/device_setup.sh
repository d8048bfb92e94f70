#!/usr/bin/env bash
# Source this on the GPU machine (no internet): installs, from carried wheels in .whl/
# and .whl/gpu/, only the distributions the machine lacks, so its own jax/flax/optax stay
# in place.
#   source benchmarks/device_setup.sh
# .whl/gpu/ (git-ignored, like .whl/) holds exactly what the machine lacks, so that one
# carried path brings it: mujoco and mujoco-mjx 3.17.0 (cp312), tyro and its
# docstring_parser and typeguard, glfw, tensorboardX, trimesh, and brax 0.14.2 with jaxopt
# and ml_collections (benchmarks/peer_brax.py); ~35 MB. Fill it with `pip download
# --no-deps --only-binary=:all: --python-version 3.12 --implementation cp --platform
# manylinux_2_28_x86_64 --platform any -d .whl/gpu NAME==VERSION` and carry [".whl/gpu"];
# `bash benchmarks/travel_size.sh .whl/gpu` checks the 64 MiB a call may send.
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
# JAX's compilation cache in the repo's git-ignored .jaxcache/: a fresh machine starts
# bare, so carry [".whl/gpu", ".jaxcache"] and the compiles of the last session's
# programs load instead (the same card kind and jax version hit; others miss and
# compile). `pack_jaxcache` (gpu_screen.sh and gpu_session.sh call it) brings the cache
# back as $OUT/jaxcache.tgz; unpack it here with `mkdir -p .jaxcache && tar xzf
# /work/.device/.../jaxcache.tgz -C .jaxcache`.
mkdir -p .jaxcache
export JAX_COMPILATION_CACHE_DIR=$PWD/.jaxcache
echo "jax cache: $(find .jaxcache -type f | wc -l) files carried in .jaxcache"
pack_jaxcache() {  # again only when an entry is newer than the last packing
  [ -n "${OUT:-}" ] && [ -d "$JAX_COMPILATION_CACHE_DIR" ] || return 0
  [ -f "$OUT/jaxcache.tgz" ] && [ -z "$(find "$JAX_COMPILATION_CACHE_DIR" -type f \
    -newer "$OUT/jaxcache.tgz" | head -n 1)" ] && return 0
  tar czf "$OUT/jaxcache.tgz" -C "$JAX_COMPILATION_CACHE_DIR" . 2>/dev/null
  echo "jax cache packed: $(find "$JAX_COMPILATION_CACHE_DIR" -type f | wc -l) files, $(du -h "$OUT/jaxcache.tgz" | cut -f1)"
}
export -f pack_jaxcache  # for the scripts run as `bash benchmarks/...`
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
