"""The one error type of the planning core."""

from __future__ import annotations

__all__ = ["PlanningError", "caused_by_interrupt"]


class PlanningError(ValueError):
    """Bad input to the planning core: the message names the argument or cell and the reason.

    An unreachable goal is *not* an error: :func:`planners.plan` returns a result
    with ``found=False`` for it.

    ``argument`` names the argument at fault when the raiser knows it (the message
    starts with it too), so that a caller such as the command line can name its own
    option for it instead.
    """

    def __init__(self, message: str, *, argument: str | None = None) -> None:
        super().__init__(message)
        self.argument = argument


def caused_by_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was raised because of, a ``KeyboardInterrupt``.

    Ctrl-C inside a compiled kernel reaches Python late: the kernel returns normally with the
    interrupt pending, and CPython then raises ``SystemError("... returned a result with an
    exception set")`` from it, sometimes several deep (numba's own calls back into Python fail
    the same way first). The interrupt is somewhere down the chain of causes and contexts.
    """
    seen: set[int] = set()
    todo: list[BaseException | None] = [exc]
    while todo:
        e = todo.pop()
        if e is None or id(e) in seen:
            continue
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        todo += [e.__cause__, e.__context__]
    return False
