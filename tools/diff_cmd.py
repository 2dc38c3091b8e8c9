"""``uavplan diff ARCHIVE [B]``: approaches against each other, or two archives against each other."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from uavlog.codec import strict_json

from .archives import RunStream
from .errors import EXIT_DATA_LOSS, EXIT_OK, UsageError

COMMAND = "diff"
HELP = "compare approaches within an archive, or two archives run on the same environments"

_COLS = ("rounding_safety", "rounding", "exact_safety", "exact")
_FLIP_LIMIT = 40


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("archive", help="a run or campaign archive (A)")
    p.add_argument("other", nargs="?", help="a second archive (B) on the same environments")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--png", metavar="FILE.png", help="write a success-rate chart (with B: A and B side by side)")
    p.add_argument("--by-group", action="store_true", help="single archive: one table per campaign group (grid size or map)")
    p.add_argument("--no-summaries", action="store_true",
                   help="decode every run instead of reading the per-run summaries of format-5 archives "
                        "(the slow path; the same output)")


def _pct(r) -> str:
    if not r["n"]:
        return "-"
    return f"{100 * r['rate']:5.1f}% [{100 * r['ci95'][0]:5.1f},{100 * r['ci95'][1]:5.1f}]"


def _num(v, fmt=".3f") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def approach_text(table) -> str:
    """The single-archive table: per approach, four success rates with Wilson intervals and mean metrics."""
    lines = [f"{table['runs']} runs, {table['no_path']} without a path; success rates with 95 % Wilson intervals; "
             "metric means (min clear: the smallest clearance with the buffer)"]
    for g, approaches in table["groups"].items():
        lines.append(f"[{g}]")
        lines.append(f"{'approach':<21} {'n':>5} {'rounding+buffer':>22} {'rounding':>22} {'exact+buffer':>22} "
                     f"{'exact':>22} {'length':>8} {'max κ':>7} {'heading':>8} {'min clear':>9} {'iter':>5}")
        for a, s in approaches.items():
            lines.append(f"{a:<21} {s['n']:>5} " + " ".join(f"{_pct(s['success'][c]):>22}" for c in _COLS)
                         + f" {_num(s['mean']['length'], '.2f'):>8} {_num(s['mean']['max_curvature']):>7}"
                         f" {_num(s['mean']['heading_change'], '.2f'):>8} {_num(s['min']['clearance_safety']):>9}"
                         f" {_num(s['mean']['iterations'], '.2f'):>5}")
    return "\n".join(lines) + "\n"


def archive_diff_text(d, label_a: str = "A", label_b: str = "B") -> str:
    """The two-archive report: matched runs, search changes, per approach and verdict, the flips."""
    s = d.search
    lines = [f"A = {label_a}, B = {label_b}",
             f"matched {d.matched} runs on the same environments; only in A: {d.only_a}, only in B: {d.only_b}",
             f"search: found A {s['found_a']}, B {s['found_b']}; mean length B−A {_num(s['mean_length_delta'])}; "
             f"mean expanded B−A {_num(s['mean_expanded_delta'], '.1f')}",
             f"{'approach':<21} {'verdict':<16} {'n':>5} {'A':>7} {'B':>7} {'B−A':>8} {'pass→fail':>9} {'fail→pass':>9}"]
    for a, st in d.per_approach.items():
        for c in _COLS:
            ra, rb = st["success_a"][c], st["success_b"][c]
            delta = st["rate_delta"][c]
            lines.append(f"{a:<21} {c:<16} {st['matched']:>5} {_num(100 * ra['rate'], '6.1f')}% "
                         f"{_num(100 * rb['rate'], '6.1f')}% {_num(100 * delta, '+6.1f')}pp "
                         f"{st['pass_to_fail'][c]:>9} {st['fail_to_pass'][c]:>9}")
        md = st["mean_delta"]
        lines.append(f"{'':<21} mean B−A: length {_num(md['length'])}, max κ {_num(md['max_curvature'])}, "
                     f"heading {_num(md['heading_change'])}, clearance {_num(md['clearance_safety'])}, "
                     f"iterations {_num(md['iterations'], '.2f')}")
    if d.flips:
        lines.append(f"flips ({len(d.flips)}):")
        for f in d.flips[:_FLIP_LIMIT]:
            lines.append(f"  {f['run_a']} / {f['run_b']} {f['approach']} {f['verdict']}: {f['from']} → {f['to']}")
        if len(d.flips) > _FLIP_LIMIT:
            lines.append(f"  ... {len(d.flips) - _FLIP_LIMIT} more (--json)")
    else:
        lines.append("no verdict flipped")
    return "\n".join(lines) + "\n"


def _dump(obj) -> None:
    json.dump(strict_json(obj), sys.stdout, allow_nan=False)
    sys.stdout.write("\n")


def _chart(table, path: str, **kw) -> None:
    from uavlog.diff import success_chart

    try:
        success_chart(table, path, **kw)
    except OSError as exc:
        raise UsageError(f"--png {path}: {exc.strerror or exc}") from None
    print(f"chart: {path}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from uavlog.diff import ab_table, approach_table, diff_archives

    if args.other is None:
        stream = RunStream(args.archive)
        runs = stream.facts_or_runs(summaries=not args.no_summaries, flights=True)  # flight limits do not matter here
        table = approach_table(runs, by_group=args.by_group)
        if args.png:
            _chart(table, args.png)
        if args.json:
            _dump(table)
        else:
            sys.stdout.write(approach_text(table))
        return stream.exit_code()
    if args.by_group:
        raise UsageError("--by-group is for a single archive")
    sa, sb = RunStream(args.archive, label="A"), RunStream(args.other, label="B")
    # flight limits do not change what diff compares (flights=True)
    a, b = (s.facts_or_runs(summaries=not args.no_summaries, flights=True) for s in (sa, sb))
    d = diff_archives(a, b)
    if d.matched == 0:
        raise UsageError(f"no run of {sa.path} ({sa.read} runs) matches a run of {sb.path} ({sb.read} runs): "
                         "the two archives were not run on the same environments")
    if args.png:
        _chart(ab_table(d, f"A: {Path(sa.path).name}", f"B: {Path(sb.path).name}"), args.png,
               title="Matched success rate")
    if args.json:
        _dump({"a": sa.path, "b": sb.path, **d.to_dict()})
    else:
        sys.stdout.write(archive_diff_text(d, sa.path, sb.path))
    codes = (sa.exit_code(), sb.exit_code())  # both, so that both notes are printed
    return EXIT_DATA_LOSS if any(codes) else EXIT_OK
