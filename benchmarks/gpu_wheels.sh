#!/usr/bin/env bash
# Fills .whl/gpu/ (git-ignored) with the wheels the GPU machine lacks, for Python 3.12
# (device_setup.sh installs them there), and checks that a call carrying it fits the
# device tool's 64 MiB. Run it here, before the first device call of a fresh checkout:
# a call that carries a missing .whl/gpu starts a machine without mujoco.
#   bash benchmarks/gpu_wheels.sh          # downloads what is missing; exit 1 if any fails
#   bash benchmarks/gpu_wheels.sh --check  # only checks; exit 1 if a wheel is missing
# The mujoco wheel is stripped of what training never imports (benchmarks/strip_wheel.py),
# also when it was downloaded earlier.
set -u
cd "$(git rev-parse --show-toplevel)"
# the machine has jax, flax, optax, orbax, numpy, pyyaml, tqdm; these it lacks
# (mujoco-mjx pinned as in pyproject.toml; brax and its two for benchmarks/peer_brax.py)
WHEELS=(mujoco==3.17.0 mujoco-mjx==3.17.0 tyro==1.0.17 docstring-parser==0.18.0
        typeguard==4.7.0 glfw==2.11.1 tensorboardx==2.6.5 trimesh==5.2.5 brax==0.14.2
        jaxopt==0.8.5 ml-collections==1.1.0)
dir=.whl/gpu
mkdir -p "$dir"
have() {  # a wheel of NAME==VERSION in $dir (wheel names use _ for - and any case)
  local name=${1%%==*} version=${1##*==}
  name=$(echo "$name" | tr '-' '_')
  compgen -G "$dir/${name}-${version}-*.whl" >/dev/null ||
    ls "$dir" 2>/dev/null | grep -qi "^${name}-${version}-.*\.whl$"
}
missing=()
for w in "${WHEELS[@]}"; do have "$w" || missing+=("$w"); done
if [ "${1:-}" = "--check" ]; then
  if [ ${#missing[@]} -gt 0 ]; then
    echo "missing in $dir: ${missing[*]} (run: bash benchmarks/gpu_wheels.sh)"; exit 1
  fi
  echo "$dir holds all ${#WHEELS[@]} wheels"
else
  for w in "${missing[@]}"; do
    echo "downloading $w"
    python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
      --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux2014_x86_64 \
      --platform manylinux_2_17_x86_64 --platform any -d "$dir" "$w" 2>/dev/null ||
      { echo "error: cannot download $w"; exit 1; }
  done
  for w in "${WHEELS[@]}"; do have "$w" || { echo "error: $w is still missing"; exit 1; }; done
  # mujoco without MuJoCo Studio and the Filament renderer, which training never imports:
  # 26.6 -> ~9 MB, room for the tree (benchmarks/strip_wheel.py)
  # (STRIP=0 keeps the full wheel: rm .whl/gpu/mujoco-* first to download it again)
  [ "${STRIP:-1}" = 0 ] || python3 benchmarks/strip_wheel.py "$dir"/mujoco-*.whl || exit 1
  echo "$dir holds all ${#WHEELS[@]} wheels"
fi
bash benchmarks/travel_size.sh "$dir"
