#!/usr/bin/env bash
# Sourced by benchmarks/device_setup.sh (tests/test_jaxcache_sh.py checks it).
# JAX's compilation cache in the repo's git-ignored .jaxcache/: a fresh machine starts
# bare, so carry [".whl/gpu", ".jaxcache"] and the compiles of the last session's
# programs load instead (the same card kind and jax version hit; others miss and
# compile). `pack_jaxcache` (gpu_screen.sh and gpu_session.sh call it) brings the cache
# back as $OUT/jaxcache.tgz; unpack it in the checkout that makes the calls with
# `mkdir -p .jaxcache && tar xzf PATH/jaxcache.tgz -C .jaxcache`.
# A directory already set in JAX_COMPILATION_CACHE_DIR is kept.
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$PWD/.jaxcache}
mkdir -p "$JAX_COMPILATION_CACHE_DIR"
echo "jax cache: $(find "$JAX_COMPILATION_CACHE_DIR" -type f | wc -l) files carried in $JAX_COMPILATION_CACHE_DIR"
pack_jaxcache() {  # again only when an entry is newer than the last packing
  [ -n "${OUT:-}" ] && [ -d "$JAX_COMPILATION_CACHE_DIR" ] || return 0
  [ -f "$OUT/jaxcache.tgz" ] && [ -z "$(find "$JAX_COMPILATION_CACHE_DIR" -type f \
    -newer "$OUT/jaxcache.tgz" | head -n 1)" ] && return 0
  tar czf "$OUT/jaxcache.tgz" -C "$JAX_COMPILATION_CACHE_DIR" .
  echo "jax cache packed: $(find "$JAX_COMPILATION_CACHE_DIR" -type f | wc -l) files, $(du -h "$OUT/jaxcache.tgz" | cut -f1)"
}
export -f pack_jaxcache  # for the scripts run as `bash benchmarks/...`
