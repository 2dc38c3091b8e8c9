"""The ``uavplan`` console script: thin subcommands over the libraries.

Results go to stdout (``--json`` for machine-readable output), diagnostics to stderr.
Exit codes (docs/design.md, ``tools.errors``): 0 ok, 1 the work ran and found a failure,
2 bad usage or bad input, 3 completed with recoverable data loss. A closed stdout
(``uavplan recheck A.mcap --csv | head``) ends the command quietly with 0, as ``cat``
or ``grep`` would from the reader's side: the reader asked for no more.

The command modules import the numba-heavy libraries inside their ``run``, so
``uavplan --help`` or ``--version`` loads none of them.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from typing import Sequence

from . import (bench_cmd, campaign_cmd, check_cmd, diff_cmd, export_cmd, fly_cmd, plan_cmd, recheck_cmd, replay_cmd,
               report_cmd, screenshot_cmd)
from .errors import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, UsageError

__all__ = ["main", "build_parser", "COMMANDS", "version"]

#: Every command, in the order ``uavplan --help`` lists them. Each module has
#: ``COMMAND`` (its name), ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS = (plan_cmd, fly_cmd, replay_cmd, recheck_cmd, check_cmd, diff_cmd, campaign_cmd, report_cmd, export_cmd, bench_cmd,
            screenshot_cmd)


class _Parser(argparse.ArgumentParser):
    # "-1,5" and "-1,1,1" are values, not options: argparse's own test takes only "-1" or
    # "-1.5" for a number, so `--start -1,5` failed with "expected one argument" before
    # the value could be checked. No option of uavplan starts with a digit.
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        self.exit(EXIT_USAGE, f"uavplan: error: {message}\n")


def version() -> str:
    """The installed uavplan version (the source tree's, when it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version as dist_version

    try:
        return dist_version("uavplan")
    except PackageNotFoundError:  # pragma: no cover - run from a clone that was never installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="uavplan", description="Any-angle planning and Bézier smoothing for multirotor UAVs.")
    parser.add_argument("--version", action="version", version=f"uavplan {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in COMMANDS:
        p = sub.add_parser(mod.COMMAND, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _stdout_closed() -> int:
    """The reader of stdout went away: stop quietly, and keep Python from failing at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the flush at interpreter exit now goes nowhere
    except (OSError, ValueError):  # pragma: no cover - stdout without a file descriptor
        pass
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``uavplan`` script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(f"uavplan: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for a command to quote back (campaign's resume)
    if not getattr(args, "_run", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    from planners.errors import PlanningError, caused_by_interrupt
    from uavlog.errors import ArchiveError

    try:
        code = args._run(args)
        sys.stdout.flush()  # a closed pipe shows here at the latest, while it can still be handled
    except BrokenPipeError:  # before OSError, of which it is one
        return _stdout_closed()
    except (UsageError, PlanningError) as exc:
        print(f"uavplan {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ArchiveError as exc:  # a file that is not (or no longer) a readable uavplan archive
        print(f"uavplan {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # an output or input path the system refuses (permissions, a directory, ...)
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"uavplan {args.command}: error: cannot use{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print(f"uavplan {args.command}: error: out of memory (the input is too large for this machine)", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"uavplan {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SystemError as exc:  # Ctrl-C inside a compiled kernel surfaces as one (planners.errors.caused_by_interrupt)
        if not caused_by_interrupt(exc):
            raise
        print(f"uavplan {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
