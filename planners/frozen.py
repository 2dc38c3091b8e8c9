"""Kernel results handed to Python read-only, without a ``setflags`` call each.

numba gives Python a kernel's array as writable or not by the array's numba type
(``NRT_adapt_ndarray_to_python``: a read-only type makes a read-only ndarray).
:func:`frozen` casts an array to its read-only type inside a kernel, so a result the
records keep read-only (:mod:`planners.arrays`) comes back so: about 0.13 µs saved per
array, some thirty a run. The cast changes the type only (the same data, the same
reference count); an array frozen inside a kernel cannot be written there after.

Called from Python (a kernel's source run as Python, :mod:`tools.first_run`) it sets the
flag itself: the same arrays either way.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic, overload

__all__ = ["frozen"]


def frozen(a: np.ndarray) -> np.ndarray:
    """``a``, no longer writable (in a kernel: typed read-only)."""
    a.setflags(write=False)
    return a


@intrinsic
def _as_readonly(typingctx, a):
    if not isinstance(a, types.Array):
        return None
    ro = a.copy(readonly=True)

    def codegen(context, builder, sig, args):
        return impl_ret_borrowed(context, builder, sig.return_type, args[0])

    return ro(a), codegen


@overload(frozen, jit_options={"cache": True})
def _frozen(a):
    if isinstance(a, types.Array):
        return lambda a: _as_readonly(a)
    return None
