"""symmrl: mirror-symmetric PPO for legged robots in JAX + MuJoCo MJX."""

from symmrl import _xla_flags

_xla_flags.apply()  # before any JAX backend starts; see symmrl/_xla_flags.py
