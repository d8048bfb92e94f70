"""symmrl: mirror-symmetric PPO for legged robots in JAX + MuJoCo MJX."""

from symmrl import _quiet_mjx, _xla_flags

_xla_flags.apply()  # before any JAX backend starts; see symmrl/_xla_flags.py
_quiet_mjx.install()  # MJX's "Failed to import warp" lines off stdout; see symmrl/_quiet_mjx.py
