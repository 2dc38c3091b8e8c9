"""A cycle counter for kernels that do the work of several timed phases in one call.

:func:`cycles` in a kernel reads the processor's cycle counter (LLVM's ``readcyclecounter``:
``rdtsc`` on x86-64, a few nanoseconds); called from Python (a kernel's source run as Python,
:mod:`tools.first_run`) it is :func:`time.perf_counter_ns`. A kernel returns the differences,
and Python shares out the wall-clock seconds of the call between the phases in their
proportion (:func:`split`): the phases' sum stays the measured time of the call, and their
split is the kernel's own. Where the counter reads nothing (LLVM gives 0 on targets without
one), the call is charged to its first phase whole.
"""

from __future__ import annotations

import time

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, overload

__all__ = ["cycles", "split"]


def cycles() -> int:
    """The cycle counter (in a kernel); nanoseconds of :func:`time.perf_counter_ns` in Python."""
    return time.perf_counter_ns()


@intrinsic
def _read_cycle_counter(typingctx):
    def codegen(context, builder, sig, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(64), []),
                                            "llvm.readcyclecounter")
        return builder.call(fn, [])

    return types.int64(), codegen


@overload(cycles, jit_options={"cache": True})
def _cycles():
    return lambda: _read_cycle_counter()


def split(seconds: float, counts: list[int]) -> list[float]:
    """``seconds`` shared out in proportion to ``counts`` (cycles per phase; a negative one, from a
    counter that jumped, as 0); all to the first phase when they sum to nothing."""
    counts = [c if c > 0 else 0 for c in counts]
    total = sum(counts)
    if total <= 0:
        return [seconds] + [0.0] * (len(counts) - 1)
    return [seconds * c / total for c in counts]
