"""numba compiles each function of ``planners`` under a lock shared by every process that uses the same cache.

numba writes a function's cache index (its signatures and their data files) by reading it,
adding the new entry and renaming a new file into place. Two processes compiling one
function into one cache at once can each add an entry under the same data-file number, so
that one signature's index entry names the other signature's machine code. A first plan
compiles in the background (``tools.first_run``) while the user goes on planning, running
campaigns or the tests, so this is guarded everywhere, not only in the processes that share
a first plan's work: :meth:`Dispatcher.compile` (where numba loads a signature from the
cache or compiles and saves it) of every numba function of ``planners`` holds an exclusive
``flock`` on that function's lock file (:func:`guard`, at the end of each module with
kernels). A second process that needs the function meanwhile waits, then loads the first
one's work. The lock directory is one per user and cache directory, in the temporary
directory (:func:`lock_dir`). Per function, not per signature, so two processes never
write one index at once; a lock is released when its file is closed or its holder dies.
Without ``fcntl`` (not POSIX) nothing is locked.

The same guard keeps the cache honest across files (:func:`_check_sources`): numba checks a
cached function against the stamp of its own source file only, so a kernel that calls a
helper of another module (the judge calls the construction's sampling, the search the
line of sight) would load its old machine code after an edit, or a ``git pull``, of that
other module alone — the README installs uavplan editable. Before the first load from a
cache directory, each process compares a hash of every ``planners`` source file with the
one stored there (``uavplan-sources.sha256``), and when they differ (or none is stored)
removes numba's cache files of the directory first, so that everything compiles again.
"""

from __future__ import annotations

import hashlib
import os
import tempfile

try:
    import fcntl
except ImportError:  # not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["guard", "lock_dir", "lock_path", "override", "sources_hash", "STAMP_NAME"]

#: The file in a cache directory that holds :func:`sources_hash` of the code cached there.
STAMP_NAME = "uavplan-sources.sha256"

#: The lock directory every guarded function uses instead of :func:`lock_dir`'s, when set
#: (``tools.compile_note._compile_locks``, for its tests).
override: str | None = None
_dirs: dict[str, str] = {}
_checked: set[str] = set()  # cache directories whose stamp this process has checked


def lock_dir(cache_path: str) -> str:
    """The lock directory of numba cache directory ``cache_path`` (made if missing): one per user and cache.

    A directory there that another user owns, or that others may write, is not used: a
    fresh one is made instead (shared with nobody).
    """
    d = _dirs.get(cache_path)
    if d is None:
        uid = os.getuid() if hasattr(os, "getuid") else 0
        d = os.path.join(tempfile.gettempdir(),
                         f"uavplan-compile-{uid}-{hashlib.sha1(cache_path.encode()).hexdigest()[:12]}")
        try:
            os.makedirs(d, mode=0o700, exist_ok=True)
            st = os.stat(d)
            if st.st_uid != uid or st.st_mode & 0o077:
                d = tempfile.mkdtemp(prefix="uavplan-compile-")
        except OSError:
            d = tempfile.mkdtemp(prefix="uavplan-compile-")
        _dirs[cache_path] = d
    return d


def lock_path(locks: str, module: str, name: str) -> str:
    """The lock file of function ``module.name`` in lock directory ``locks``."""
    return os.path.join(locks, f"{module}.{name}.lock")


def _cache_path(dispatcher) -> str:
    try:
        return dispatcher._cache._cache_path
    except AttributeError:  # a numba whose cache internals differ: the module's directory stands in
        return os.path.dirname(os.path.abspath(dispatcher.py_func.__code__.co_filename))


def sources_hash() -> str:
    """SHA-256 of every source file of ``planners`` (names and bytes, in name order)."""
    here = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha256()
    for name in sorted(n for n in os.listdir(here) if n.endswith(".py")):
        with open(os.path.join(here, name), "rb") as f:
            h.update(name.encode() + b"\0" + f.read() + b"\0")
    return h.hexdigest()


def _check_sources(cache_path: str, locks: str) -> None:
    """Remove numba's cache files in ``cache_path`` unless they were written from these sources (see the module)."""
    if cache_path in _checked:
        return
    fd = os.open(os.path.join(locks, "sources.lock"), os.O_CREAT | os.O_RDWR, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        stamp = os.path.join(cache_path, STAMP_NAME)
        want = sources_hash()
        try:
            with open(stamp) as f:
                have = f.read().strip()
        except OSError:
            have = None
        if have != want and os.path.isdir(cache_path):
            for name in os.listdir(cache_path):
                if name.endswith((".nbi", ".nbc")):
                    try:
                        os.remove(os.path.join(cache_path, name))
                    except OSError:
                        pass
            try:
                tmp = f"{stamp}.{os.getpid()}"
                with open(tmp, "w") as f:
                    f.write(want + "\n")
                os.replace(tmp, stamp)
            except OSError:  # a cache numba cannot write either: it compiles in memory, nothing to keep honest
                pass
        _checked.add(cache_path)
    finally:
        os.close(fd)


def _locked_compile(dispatcher):
    from numba.core import sigutils

    compile_ = dispatcher.compile  # the bound method
    module, name = dispatcher.py_func.__module__, dispatcher.py_func.__qualname__

    def compile(sig):
        args, _ = sigutils.normalize_signature(sig)
        if tuple(args) in dispatcher.overloads:  # compiled or loaded here already
            return compile_(sig)
        where = _cache_path(dispatcher)
        _check_sources(where, lock_dir(where))
        locks = override or lock_dir(where)
        fd = os.open(lock_path(locks, module, name), os.O_CREAT | os.O_RDWR, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            return compile_(sig)  # loads the other process's work from the cache, or compiles and saves
        finally:
            os.close(fd)  # releases the lock

    return compile


def guard(namespace: dict) -> None:
    """Guard every numba function defined in the module of ``namespace`` (its ``globals()``), once."""
    if fcntl is None:
        return
    from numba.core.dispatcher import Dispatcher

    module = namespace["__name__"]
    for obj in list(namespace.values()):
        if isinstance(obj, Dispatcher) and obj.py_func.__module__ == module and "compile" not in vars(obj):
            obj.compile = _locked_compile(obj)
