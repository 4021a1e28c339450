"""A writable cache directory for the compiled kernels, chosen before numba looks for one.

numba caches ``@njit(cache=True)`` functions next to their source
(``physics/dynamics/__pycache__``) or, when that is not writable, in the user's cache
directory (``$XDG_CACHE_HOME`` or ``~/.cache``); when neither is writable
(a read-only install with an unwritable or missing HOME, as in some
containers and CI sandboxes) every decoration fails with "no locator
available". :func:`configure` then points numba at a directory in the
system's temporary directory instead (``NUMBA_CACHE_DIR``), before numba is
imported, so the kernels still compile and are cached.

:func:`configure` also turns on LLVM's SLP (superword-level parallelism) vectoriser for
numba (``NUMBA_SLP_VECTORIZE=1``; numba leaves it off by default), unless the user set that
variable: the RK4 kernel holds eight crossings as eight-element tuples and relies on it to
turn their arithmetic into SIMD instructions (``physics/dynamics/_kernel.py``). It changes
no result: without fast-math flags LLVM neither contracts nor reorders floating-point
operations (the kernel's fused multiply-adds are explicit ``llvm.fma`` calls, the same in a
vector lane as in scalar code), and a vector lane computes exactly what the scalar operation
would.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

__all__ = ["configure"]


def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, p = tempfile.mkstemp(dir=d, prefix=".bridgelife-probe-")
        os.close(fd)
        os.unlink(p)
        return True
    except OSError:
        return False


def _enable_slp() -> None:
    if "NUMBA_SLP_VECTORIZE" in os.environ:  # the user's choice stands
        return
    os.environ["NUMBA_SLP_VECTORIZE"] = "1"
    if "numba" in sys.modules:  # read already: takes effect if nothing was compiled yet
        sys.modules["numba"].config.SLP_VECTORIZE = 1


def configure() -> str | None:
    """Set ``NUMBA_CACHE_DIR`` to a temporary directory if numba would find no writable one.

    Returns the directory chosen, or ``None`` when numba's own choice works (or the
    user set ``NUMBA_CACHE_DIR``). Also enables numba's SLP vectoriser (module docstring).
    """
    _enable_slp()
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    if _writable(Path(__file__).resolve().parent / "dynamics" / "__pycache__"):
        return None
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    if _writable(Path(xdg) / "numba"):
        return None
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    d = Path(tempfile.gettempdir()) / f"bridgelife-numba-cache-{uid}"
    if not _writable(d):
        return None
    os.environ["NUMBA_CACHE_DIR"] = str(d)
    if "numba" in sys.modules:  # numba already read its configuration: tell it directly
        sys.modules["numba"].config.CACHE_DIR = str(d)
    return str(d)


configure()  # on import of the package, before any kernel module imports numba
