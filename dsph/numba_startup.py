"""numba's start-up in a run, made cheaper where dsph's kernels allow it.

Before its first compilation or cache load, numba probes for BLAS by importing
`scipy.linalg.cython_blas`, which imports all of scipy.linalg: about a quarter of a second per
process, spent on every run, test and sweep point. dsph's kernels call no BLAS (no np.dot or
np.linalg inside a jitted function), so a run answers the probe "no BLAS" and scipy.linalg
stays unimported unless something else asks for it (which then imports it as usual).
"""

from __future__ import annotations

import sys

_PROBED = "scipy.linalg.cython_blas"


def skip_blas_probe() -> None:
    """Let numba register its array functions without BLAS (idempotent; a no-op when
    scipy.linalg, or numba's array functions, are already imported)."""
    if _PROBED in sys.modules or "numba.np.arraymath" in sys.modules:
        return
    sys.modules[_PROBED] = None  # an import of it now fails at once
    try:
        import numba.np.arraymath  # noqa: F401  (runs the probe)
    finally:
        del sys.modules[_PROBED]
