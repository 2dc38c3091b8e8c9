"""Say so on stderr before numba compiles the kernels (the first run after an install or a change).

numba compiles a kernel on its first call and caches the machine code beside the
source (``cache=True``); a later process loads it in a fraction of a second. Whether the
cache holds a kernel is read from numba's cache index for it, which numba itself checks
against the source file's stamp, so an edited module counts as not cached. The note is
printed *before* the work starts, only when a kernel the command calls has no cached
code.
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["PLAN_KERNELS", "uncached_kernels", "note_first_compilation"]

#: The kernels a ``plan`` calls from Python (module, function): the search, the Bézier
#: construction and sampling, both validators (each judging both safety settings) and the
#: shape metrics. Their callees compile with them.
PLAN_KERNELS = (
    ("planners.search_kernel", "search"),
    ("planners.bezier", "_construct_kernel"),
    ("planners.bezier", "_sample_kernel"),
    ("planners.validate", "_rounding_classes"),
    ("planners.validate", "_exact_kernel"),
    ("planners.metrics", "_metrics_kernel"),
)

_noted = False


def _cached(dispatcher) -> bool | None:
    """Whether numba's cache holds code for ``dispatcher`` (None: cannot tell)."""
    try:
        if dispatcher.signatures:  # compiled or loaded in this process already
            return True
        index = dispatcher._cache._cache_file._load_index()  # {} when missing or stale
    except Exception:  # a numba whose cache internals differ: say nothing rather than guess
        return None
    return bool(index)


def uncached_kernels(kernels=PLAN_KERNELS) -> list[str]:
    """The kernels of ``kernels`` that numba will compile on their first call."""
    out = []
    for module, name in kernels:
        if _cached(getattr(importlib.import_module(module), name)) is False:
            out.append(f"{module}.{name}")
    return out


def note_first_compilation(kernels=PLAN_KERNELS, stream=None) -> bool:
    """Print one line on stderr if a kernel will be compiled first; returns whether it printed."""
    global _noted
    if _noted or not uncached_kernels(kernels):
        return False
    _noted = True
    print("uavplan: compiling the planners with numba (first run after an install or a change only; "
          "about 20-60 s) ...", file=stream or sys.stderr, flush=True)
    return True
