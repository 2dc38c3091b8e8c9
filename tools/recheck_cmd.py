"""``uavplan recheck ARCHIVE``: audit the archived rounding verdicts with the exact validator."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

from uavlog.codec import strict_json

from .archives import RunStream, check_archive_path
from .errors import EXIT_DATA_LOSS, EXIT_FAILURE, EXIT_OK, UsageError
from .paths import check_output_file, derived_path

COMMAND = "recheck"
HELP = "re-check archived trajectories with the exact validator (false negatives of the rounding validator)"

#: How many disagreements the text output lists (all of them are in --json/--csv and the result archive).
TEXT_LIST_LIMIT = 50


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("archive", help="a run or campaign .mcap archive (never modified)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print the whole result as JSON")
    out.add_argument("--csv", action="store_true", help="print the disagreements as CSV")
    p.add_argument("--fail-on", choices=["false-negatives", "false-positives", "any"], default=None,
                   help="exit 1 when such a disagreement is found (before exit 3 for a truncated archive)")
    p.add_argument("--audit", metavar="FILE.rrd", help="write a Rerun recording that walks through the disagreements")
    res = p.add_mutually_exclusive_group()
    res.add_argument("--result", metavar="FILE.mcap",
                     help="the recheck result archive to write (default: ARCHIVE's name with .mcap replaced by "
                          ".recheck.mcap, beside it)")
    res.add_argument("--no-result", action="store_true", help="do not write the recheck result archive")
    p.add_argument("--summary", action="store_true",
                   help="print the stored result (--result, default ARCHIVE.recheck.mcap) of an earlier recheck of "
                        "this archive instead of re-checking: only if it was made by today's validator on the "
                        "archive as it is now (else exit 2, saying why); the same output as that recheck")


def _rate(v: float) -> str:
    return "-" if v is None or math.isnan(v) else f"{100 * v:.1f}%"


def table_text(res) -> str:
    """The text report: one confusion row per approach and safety setting, then the disagreements."""
    lines = [f"recheck of {res.source['path']} ({res.runs} runs, {res.no_path} without a path, "
             f"sha256 {res.source['sha256'][:12]})",
             f"{'approach':<21} {'buffer':<6} {'n':>6} {'both pass':>9} {'both fail':>9} {'false neg':>9} "
             f"{'false pos':>9} {'FN rate':>8} {'FP rate':>8} {'unsafe/pass':>11} {'rounding':>8} {'exact':>7} "
             f"{'missed samples':>14}"]
    for r in res.table():
        lines.append(f"{r['approach']:<21} {'yes' if r['safety'] else 'no':<6} {r['trajectories']:>6} "
                     f"{r['agree_pass']:>9} {r['agree_fail']:>9} {r['false_negative']:>9} {r['false_positive']:>9} "
                     f"{_rate(r['false_negative_rate']):>8} {_rate(r['false_positive_rate']):>8} "
                     f"{_rate(r['unsafe_pass_rate']):>11} {_rate(r['rounding_pass_rate']):>8} "
                     f"{_rate(r['exact_pass_rate']):>7} {r['missed_samples']:>14}")
    lines.append("FN rate = false negatives / exact failures; FP rate = false positives / exact passes; "
                 "unsafe/pass = false negatives / rounding passes")
    lines.append(f"disagreements: {len(res.disagreements)} "
                 f"({res.count('false_negative')} false negatives, {res.count('false_positive')} false positives)")
    for d in res.disagreements[:TEXT_LIST_LIMIT]:
        lines.append(f"  {d.run_id} {d.approach} {'buffer' if d.safety else 'no buffer'}: "
                     f"{d.outcome.replace('_', ' ')}, clearance {d.clearance:.4f}, "
                     f"{len(d.sample_indices)} samples differ; {d.where()}")
    if len(res.disagreements) > TEXT_LIST_LIMIT:
        lines.append(f"  ... {len(res.disagreements) - TEXT_LIST_LIMIT} more (see --json / --csv / the result archive)")
    if res.archived_exact_mismatches:
        lines.append(f"note: {res.archived_exact_mismatches} archived exact verdicts differ from today's exact validator")
    return "\n".join(lines) + "\n"


def _stored(args: argparse.Namespace, target: Path):
    """``--summary``: the stored result of an earlier recheck, if it answers for this archive today."""
    from uavlog.errors import ArchiveError
    from uavlog.recheck import StaleResult, stored_result

    if args.no_result or args.audit:
        raise UsageError(f"--summary prints a stored result: not with {'--no-result' if args.no_result else '--audit'}")
    if not target.is_file():
        raise UsageError(f"--summary: no recheck result {target}; run `uavplan recheck {args.archive}` first")
    try:
        result = stored_result(target, args.archive)
    except StaleResult as exc:
        raise UsageError(f"--summary: {exc}; run `uavplan recheck {args.archive}` to re-check") from None
    except ArchiveError as exc:
        raise UsageError(f"--summary: {exc}") from None
    print(f"recheck result: {target} (stored; made by today's validator on this archive, sha256 "
          f"{result.source['sha256'][:12]})", file=sys.stderr)
    return result


def _print(args: argparse.Namespace, result) -> None:
    if args.json:
        json.dump(strict_json(result.to_dict()), sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    elif args.csv:
        w = csv.writer(sys.stdout)
        w.writerow(["run_id", "run_index", "approach", "safety", "outcome", "clearance", "sample_indices",
                    "intervals", "interval_samples", "contacts", "contact_cells"])
        for d in result.disagreements:
            w.writerow([d.run_id, d.run_index, d.approach, d.safety, d.outcome, d.clearance,
                        " ".join(map(str, d.sample_indices)), json.dumps(d.intervals), json.dumps(d.interval_samples),
                        json.dumps(d.contacts), json.dumps(d.contact_cells)])
    else:
        sys.stdout.write(table_text(result))


def _exit_code(args: argparse.Namespace, result, code: int) -> int:
    fn, fp = result.count("false_negative"), result.count("false_positive")
    wanted = {"false-negatives": fn, "false-positives": fp, "any": fn + fp}.get(args.fail_on or "", 0)
    return EXIT_FAILURE if wanted else code


def run(args: argparse.Namespace) -> int:
    from uavlog.recheck import RecheckResult, file_digest, recheck_run, write_recheck_archive

    src = check_archive_path(args.archive).resolve()
    target = None if args.no_result else Path(args.result) if args.result else derived_path(args.archive, "recheck", ".mcap")
    if args.summary:
        result = _stored(args, target if target is not None else derived_path(args.archive, "recheck", ".mcap"))
        _print(args, result)
        code = EXIT_OK
        if result.truncated:  # as the recheck that made it said
            print(f"warning: {result.truncated}", file=sys.stderr)
            code = EXIT_DATA_LOSS
        return _exit_code(args, result, code)
    for what, p, suffix in (("--result", target, ".mcap"), ("--audit", args.audit, ".rrd")):
        if p is not None and Path(p).resolve() == src:
            raise UsageError(f"{what} must not be the source archive (it is never modified)")
        if p is not None:
            check_output_file(p, what, suffix=suffix)
    stream = RunStream(args.archive)
    try:
        result = RecheckResult(source=file_digest(args.archive))
    except OSError as exc:
        raise UsageError(f"{args.archive}: cannot read: {exc.strerror or exc}") from None
    audit = None

    def recorder():
        # Made on first use, so that a file found unreadable leaves no audit behind.
        nonlocal audit
        if audit is None:
            from uavlog.audit import AuditRecorder

            try:
                audit = AuditRecorder(Path(args.audit), source=args.archive)
            except OSError as exc:
                raise UsageError(f"--audit {args.audit}: {exc.strerror or exc}") from None
        return audit

    try:
        for run_ in stream:
            for d, rec, fresh in recheck_run(run_, result):
                if args.audit:
                    recorder().add(d, run_, rec, fresh)
        if args.audit:
            recorder()
    finally:
        if audit is not None:
            audit.close()
    result.truncated = stream.truncated
    if audit is not None:
        print(f"audit recording: {args.audit} ({len(result.disagreements)} disagreements; "
              f"open with: rerun {args.audit})", file=sys.stderr)
    if target is not None:
        try:
            write_recheck_archive(result, target)
        except OSError as exc:
            raise UsageError(f"cannot write the recheck result {target}: {exc.strerror or exc}") from None
        print(f"recheck result: {target}", file=sys.stderr)
    _print(args, result)
    return _exit_code(args, result, stream.exit_code())
