"""Run an evaluation campaign into one archive: parallel, ordered, resumable.

Workers (a local process pool, or a Dask cluster) compute the items of
:func:`planners.campaign_items.items`; this process writes their runs to the archive in
item order as they arrive, so the archive's messages are the same bytes whatever the
worker count and completion order (all but ``/run/timing``, the wall-clock record). Each run is flushed whole before the next
(see :class:`uavlog.archive.ArchiveWriter`), so a killed campaign loses only the runs
in flight; ``resume=True`` rewrites the whole runs already archived and continues.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from planners.campaign_items import CampaignConfig, CampaignItem, compute_item, items
from planners.errors import caused_by_interrupt

from .archive import encode_run
from .flights import encode_flight

__all__ = ["CampaignError", "ResumeError", "CampaignProgress", "run_campaign", "default_workers",
           "read_campaign_config"]


class CampaignError(RuntimeError):
    """A run of the campaign failed; the archive keeps every whole run written before it.

    Attributes
    ----------
    path : the archive.
    runs_done : whole runs in the archive (resumed ones included).
    runs_total : runs the campaign has.
    cause : the exception the campaign stopped on (also ``__cause__``).
    """

    def __init__(self, message: str, *, path: Path, runs_done: int, runs_total: int, cause: BaseException) -> None:
        super().__init__(message)
        self.path = path
        self.runs_done = runs_done
        self.runs_total = runs_total
        self.cause = cause


class ResumeError(ValueError):
    """``resume=True`` on a file that cannot be continued as this campaign.

    Attributes
    ----------
    path : the file.
    archived : the config of the campaign the file holds, or ``None`` when it holds none
        (a directory, a foreign or unreadable file).
    """

    def __init__(self, message: str, *, path: Path, archived: CampaignConfig | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.archived = archived


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


@dataclass
class CampaignProgress:
    """Counts for the progress line: runs done of total, rate, ETA, running successes."""

    total: int
    done: int = 0
    resumed: int = 0
    no_path: int = 0
    started: float = field(default_factory=time.monotonic)
    passes: Counter = field(default_factory=Counter)
    last_print: float = 0.0
    write_s: float = 0.0  # time this process spent appending runs to the archive
    flights: bool = False  # a campaign in unknown terrain: "found" means the goal was reached

    def add(self, runs: list[Any]) -> None:
        """Count runs (``EncodedRun`` records, whose summary carries what is counted)."""
        for enc in runs:
            self.done += 1
            if not enc.summary["found"]:
                self.no_path += 1
            for name, ok in enc.summary["rounding_safety"].items():
                self.passes[name] += ok

    def line(self) -> str:
        elapsed = time.monotonic() - self.started
        fresh = self.done - self.resumed
        rate = fresh / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        eta_s = "?" if eta == float("inf") else f"{int(eta // 60)}m{int(eta % 60):02d}s"
        succ = " ".join(f"{a}={n}" for a, n in sorted(self.passes.items()))
        if self.flights:
            return (f"campaign: {self.done}/{self.total} flights ({100 * self.done / max(1, self.total):.1f} %), "
                    f"{rate:.1f} flights/s, ETA {eta_s}, goal not reached {self.no_path}")
        return (f"campaign: {self.done}/{self.total} runs ({100 * self.done / max(1, self.total):.1f} %), "
                f"{rate:.1f} runs/s, ETA {eta_s}, no path {self.no_path}; rounding+buffer passes: {succ}")


def compute_encoded(config: CampaignConfig, item: CampaignItem, view: bool = False) -> list[Any]:
    """A worker's job: compute an item's runs and encode them for the archive (``view``: with their view layer)."""
    if config.unknown:  # flights into unknown terrain (no view layer)
        return [encode_flight(r) for r in compute_item(config, item)]
    return [encode_run(r, view=view) for r in compute_item(config, item)]


def _compute(args: tuple[CampaignConfig, CampaignItem, bool]) -> list[Any]:
    return compute_encoded(*args)


def _parent_death_signal(sig: int) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux ``PR_SET_PDEATHSIG``)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl(1, int(sig), 0, 0, 0) == 0  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        return False


def _orphan_guard(parent: int) -> None:
    """Pool initializer: end this worker, silently, as soon as the campaign process dies (``kill -9``).

    An orphaned worker would otherwise finish its item and die on the broken result pipe
    with a BrokenPipeError traceback. On Linux the kernel kills it when its parent dies;
    elsewhere a thread watches the parent's pid. The kernel closes a dying parent's end of the result
    pipe before it sends that signal, so a worker writing its result in between would get EPIPE:
    SIGPIPE's default action (Python ignores it) ends the worker there, silently, too.
    """
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    if _parent_death_signal(signal.SIGKILL):
        if os.getppid() != parent:  # the parent died before the signal was armed
            os._exit(0)
        return

    def watch() -> None:  # pragma: no cover - non-Linux
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(0)

    threading.Thread(target=watch, name="uavplan-orphan-guard", daemon=True).start()  # pragma: no cover


def _local_results(config: CampaignConfig, todo: list[CampaignItem], workers: int, view: bool) -> Iterator[list[Any]]:
    if workers <= 1:
        for it in todo:
            yield compute_encoded(config, it, view)
        return
    import multiprocessing as mp

    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    with ctx.Pool(workers, initializer=_orphan_guard, initargs=(os.getpid(),)) as pool:
        # imap keeps item order; a small chunk keeps in-flight work (and loss on a kill) small.
        yield from pool.imap(_compute, [(config, it, view) for it in todo], chunksize=1)


def _dask_results(config: CampaignConfig, todo: list[CampaignItem], scheduler: Any, view: bool) -> Iterator[list[Any]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ImportError("a Dask scheduler needs the 'distributed' extra: pip install -e '.[distributed]'",
                          name="distributed") from None
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = {client.submit(compute_encoded, config, it, view, pure=False): it.position for it in todo}
        pending: dict[int, list[Any]] = {}
        order = [it.position for it in todo]
        k = 0
        for fut in as_completed(futures):
            pending[futures[fut]] = fut.result()
            fut.release()
            while k < len(order) and order[k] in pending:
                yield pending.pop(order[k])
                k += 1
    finally:
        if client is not scheduler:
            client.close()


def read_campaign_config(path: str | os.PathLike) -> CampaignConfig:
    from .archive import read_campaign

    meta = read_campaign(path)
    if meta is None:
        raise ValueError(f"{path}: not a campaign archive (no campaign metadata record)")
    return CampaignConfig.from_dict(meta["config"])


def run_campaign(
    config: CampaignConfig,
    path: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    resume: bool = False,
    progress: Callable[[CampaignProgress], None] | None = None,
    view: bool = False,
) -> CampaignProgress:
    """Compute every run of ``config`` and archive it at ``path``; returns the final counts.

    With ``resume`` an existing (possibly truncated) archive at ``path`` must hold the
    same config: its whole items are kept (as archived, view layer or not) and the campaign
    continues after them. ``view``: give each new run its view layer
    (:mod:`uavlog.foxglove_view`).
    """
    from .archive import ArchiveWriter, iter_encoded_runs, with_summary
    from .errors import ArchiveError, TruncatedArchive

    path = Path(path)
    all_items = items(config)
    n_alg = len(config.algorithms)
    prog = CampaignProgress(total=len(all_items) * n_alg, flights=config.unknown)
    resuming = resume and path.exists() and path.stat().st_size > 0
    if resuming:
        if path.is_dir():
            raise ResumeError(f"{path}: is a directory, not a campaign archive", path=path)
        try:
            old = read_campaign_config(path)
        except (ArchiveError, ValueError) as exc:
            raise ResumeError(f"cannot resume: {exc}", path=path) from None
        if old != config:
            raise ResumeError(f"{path}: the archived campaign config differs from the requested one "
                              f"(archived: {old.to_dict()})", path=path, archived=old)
    tmp = path.with_name(path.name + ".partial")
    path.parent.mkdir(parents=True, exist_ok=True)
    with ArchiveWriter(tmp, campaign={"config": config.to_dict(), "items": len(all_items)}) as writer:
        done_items = 0
        if resuming:
            # Copy the whole items' runs as archived bytes, one item at a time (memory stays flat).
            # The reader verifies every record before the cut before it yields the first run.
            item_runs: list[Any] = []
            try:
                for enc in iter_encoded_runs(path):
                    item_runs.append(with_summary(enc, str(path)))  # a format-1-4 archive's runs gain theirs
                    if len(item_runs) == n_alg:
                        for r in item_runs:
                            writer.write_run(r)
                        prog.add(item_runs)
                        done_items += 1
                        item_runs = []
            except TruncatedArchive:
                pass
            except ArchiveError as exc:  # a damaged archive: refused, and no partial copy is left behind
                writer.close()
                tmp.unlink(missing_ok=True)
                raise ResumeError(f"cannot resume: {exc}", path=path) from None
        prog.resumed = prog.done
        writer.flush()
        os.replace(tmp, path)  # the open writer keeps writing to the same file, now at `path`
        todo = all_items[done_items:]
        results = _dask_results(config, todo, scheduler, view) if scheduler is not None else \
            _local_results(config, todo, default_workers() if workers is None else workers, view)
        try:
            for runs in results:
                t = time.perf_counter()
                for run in runs:
                    writer.write_run(run)
                prog.write_s += time.perf_counter() - t
                prog.add(runs)
                if progress is not None:
                    progress(prog)
        except Exception as exc:
            if caused_by_interrupt(exc):
                # Ctrl-C inside a compiled kernel (one worker: the runs are computed here) reaches Python as a
                # SystemError ("returned a result with an exception set"), the interrupt down its chain
                raise KeyboardInterrupt from None
            raise CampaignError(f"campaign stopped after {prog.done} of {prog.total} runs: {exc}; "
                                f"the archive {path} keeps every whole run (run_campaign(..., resume=True) "
                                "continues it)", path=path, runs_done=prog.done, runs_total=prog.total,
                                cause=exc) from exc
    return prog
