"""Safe policy search on the six benchmark systems, built on :mod:`proxreg`.

The subpackages are imported explicitly (``from proxreg_rl import systems``); this module
imports nothing heavy so that ``import proxreg_rl`` stays cheap.
"""

__all__ = ["enac", "policies", "rollout", "systems"]
