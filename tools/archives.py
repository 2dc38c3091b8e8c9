"""Reading archives from the command line: streaming, progress, and the exit-code contract.

Missing, empty, foreign or unknown-version files, and archives truncated before their
first whole run ("truncated beyond use"): exit 2 with one line. A truncated archive
with whole runs: processed up to its last whole run, then a note of what was lost and
exit 3.
"""

from __future__ import annotations

import sys

from pathlib import Path
from typing import Any, Callable, Iterator

from .errors import EXIT_DATA_LOSS, EXIT_OK, UsageError
from .progress import ProgressLine

__all__ = ["RunStream", "check_archive_path"]


def check_archive_path(path: str) -> Path:
    """``path`` as a Path if it names a non-empty regular file; else :class:`UsageError`."""
    from uavlog.archive import MCAP_MAGIC

    p = Path(path)
    if not p.exists():
        raise UsageError(f"{path}: no such file")
    if p.is_dir():
        raise UsageError(f"{path}: is a directory, not an archive")
    if p.stat().st_size == 0:
        raise UsageError(f"{path}: empty file, not an MCAP archive")
    try:
        with p.open("rb") as f:
            magic = f.read(8)
    except OSError as exc:
        raise UsageError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if magic != MCAP_MAGIC:
        hint = "; it is a Rerun recording: open it with `rerun`" if magic.startswith(b"RRF") else ""
        raise UsageError(f"{path}: not an MCAP archive (bad magic bytes{hint})")
    return p


class RunStream:
    """Iterate the runs of an archive, one at a time; remembers a truncation instead of raising it.

    Parameters
    ----------
    path : the archive; checked at once (missing, directory, empty: :class:`UsageError`).
    label : the name progress lines use (default: the file name).
    progress : show "N runs read" on stderr while reading (at most twice a second).
    where : an optional predicate; runs it rejects are read (and counted) but not yielded.
    reader : what reads the archive (default :func:`uavlog.read_runs`; the flights of a campaign
        in unknown terrain: :func:`uavlog.flight_campaign.read_flight_runs`).

    Iterating raises :class:`UsageError` for a file that is not a readable archive, or
    that is truncated before its first whole run. After iterating, :attr:`truncated`
    holds the note of what a truncation lost (or ``None``), and :meth:`exit_code` gives 3
    for a truncated archive (printing the note once), else 0.
    """

    def __init__(self, path: str, *, label: str = "", progress: bool = True,
                 where: Callable[[Any], bool] | None = None, reader: Callable[[str], Iterator[Any]] | None = None) -> None:
        p = check_archive_path(path)
        self.path = str(p)
        self.label = label or p.name
        self.progress = progress
        self.where = where
        self.reader = reader
        self.truncated: str | None = None
        self.read = 0
        self.selected = 0
        self._line = ProgressLine()
        self._noted = False

    def __iter__(self) -> Iterator[Any]:
        from uavlog import read_runs
        from uavlog.errors import ArchiveError, TruncatedArchive
        from uavlog.select import WhereError

        try:
            for run in (self.reader or read_runs)(self.path):
                self.read += 1
                self._tick()
                if self.where is not None:
                    try:
                        keep = self.where(run)
                    except WhereError as exc:
                        raise UsageError(f"--where: {exc}") from None
                    if not keep:
                        continue
                self.selected += 1
                yield run
            if self.read == 0:
                raise UsageError(f"{self.path}: a valid MCAP file but it holds no uavplan run (not a uavplan archive?)")
        except TruncatedArchive as exc:
            if self.read == 0:
                raise UsageError(f"{self.path}: truncated beyond use, no whole run before the cut "
                                 f"({exc.size} bytes, {exc.lost_bytes} unusable)") from None
            self.truncated = str(exc)
        except ArchiveError as exc:
            raise UsageError(str(exc)) from None
        except OSError as exc:
            raise UsageError(f"{self.path}: cannot read: {exc.strerror or exc}") from None
        finally:
            if self.progress and self.read:
                self._line.done(f"{self.label}: {self.read} runs read")

    def facts(self, *, flights: bool = False) -> Iterator[Any] | None:
        """Every run's :class:`uavlog.summaries.RunFacts` from the archive's per-run summaries (the fast
        path), or ``None`` when the archive has none for some run (formats 1-4, a truncated file) or
        (``flights=False``) a run has flight limits: then iterate the stream (the slow path).

        A damaged archive is refused as iterating refuses it (:class:`UsageError`); the progress line
        ends as it does after iterating.
        """
        from uavlog.archive import read_run_facts
        from uavlog.errors import ArchiveError

        if self.where is not None or self.reader is not None:
            return None
        try:
            facts = read_run_facts(self.path)
        except ArchiveError as exc:
            raise UsageError(str(exc)) from None
        except OSError as exc:
            raise UsageError(f"{self.path}: cannot read: {exc.strerror or exc}") from None
        if not facts or (not flights and any(f.flight for f in facts)):
            return None
        return self._counted(facts)

    def facts_or_runs(self, *, summaries: bool = True, flights: bool = False) -> Iterator[Any]:
        """What ``report`` and ``diff`` aggregate: :meth:`facts` (unless ``summaries`` is off,
        ``--no-summaries``), else this stream of decoded runs."""
        facts = self.facts(flights=flights) if summaries else None
        return self if facts is None else facts

    def _counted(self, facts: list[Any]) -> Iterator[Any]:
        # Counted and closed as iterating counts runs, so that progress lines come in the same order.
        for f in facts:
            self.read += 1
            self.selected += 1
            yield f
        if self.progress:
            self._line.done(f"{self.label}: {self.read} runs read")

    def _tick(self) -> None:
        if self.progress:
            self._line.update(f"{self.label}: {self.read} runs read ...")

    def exit_code(self) -> int:
        """3 (and the truncation note on stderr, once) if the archive was truncated, else 0."""
        if self.truncated:
            if not self._noted:
                print(f"warning: {self.truncated}", file=sys.stderr)
                self._noted = True
            return EXIT_DATA_LOSS
        return EXIT_OK
