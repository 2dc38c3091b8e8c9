"""uavplan's recording layer: ``Run`` records to Rerun streams and MCAP archives, and archives back to runs.

Entity paths, timelines, topics and schemas live in :mod:`uavlog.schema` and are
documented in ``docs/recording.md``. The Rerun side (``log_run``, ``record_run``, ...)
is imported on first use, so archive-only work does not pay for importing rerun.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from . import schema
from .archive import ArchiveWriter, RunNotFound, list_runs, read_campaign, read_run, read_runs, write_runs
from .equality import run_differences, runs_equal
from .errors import ArchiveError, CorruptArchive, TruncatedArchive, TruncatedArchiveWarning
from .integrity import ArchiveCheck, check_archive, verify_archive
from .screenshot import ScreenshotError, graphics_available, screenshot_rrd
from .steps import StepLayout, step_layout
from .tables import tables  # the function shadows its module here: import the rest with `from uavlog.tables import ...`

_LAZY = {
    "log_run": "rerun_log", "default_blueprint": "rerun_log",
    "record_run": "record", "save_rrd": "record", "stream_run": "record", "LiveStream": "record",
    "log_flight": "flight_log", "record_flight": "flight_log", "save_flight_rrd": "flight_log", "stream_flight": "flight_log",
    # flights import planners (and numba): not for the readers of run archives
    "FlightRun": "flights", "flights_equal": "flights", "make_flight_run": "flights", "read_flights": "flights",
    "write_flights": "flights",
}

__all__ = [
    "schema",
    "log_run", "default_blueprint",
    "ArchiveWriter", "write_runs", "read_runs", "read_run", "list_runs", "read_campaign",
    "ArchiveError", "CorruptArchive", "TruncatedArchive", "TruncatedArchiveWarning", "RunNotFound",
    "check_archive", "verify_archive", "ArchiveCheck",
    "runs_equal", "run_differences",
    "record_run", "save_rrd", "stream_run", "LiveStream",
    "screenshot_rrd", "graphics_available", "ScreenshotError",
    "StepLayout", "step_layout",
    "tables",
    "FlightRun", "make_flight_run", "write_flights", "read_flights", "flights_equal",
    "log_flight", "record_flight", "save_flight_rrd", "stream_flight",
]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'uavlog' has no attribute {name!r}")
    value = getattr(import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
