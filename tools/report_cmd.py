"""``uavplan report ARCHIVE``: the campaign report, from the archive alone."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uavlog.codec import strict_json

from .archives import RunStream, check_archive_path
from .paths import check_output_dir, derived_path

COMMAND = "report"
HELP = "write the campaign report (Markdown, JSON, Fig. 15/16/19 charts) from an archive"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("archive", help="a campaign archive")
    p.add_argument("--out", metavar="DIR", default=None, help="the directory to write the report in (default: ARCHIVE's name with .mcap replaced by .report)")
    p.add_argument("--json", action="store_true", help="print the report JSON to stdout")
    p.add_argument("--no-summaries", action="store_true",
                   help="decode every run instead of reading the per-run summaries of a format-5 archive "
                        "(the slow path; the same report)")


def default_report_dir(archive: str | Path) -> Path:
    """Where the report of ``archive`` goes unless told otherwise: ``X.mcap`` → ``X.report``."""
    return derived_path(archive, "report")


def make_report(archive: str, out: str | None = None, stream: RunStream | None = None, *,
                summaries: bool = True) -> dict:
    from uavlog.archive import read_campaign
    from uavlog.report import campaign_report, write_report

    from uavlog.flight_campaign import is_flight_campaign

    meta = read_campaign(archive)
    config = (meta or {}).get("config")
    out_dir = Path(out) if out else default_report_dir(archive)
    if is_flight_campaign(config):
        from uavlog.flight_campaign import flight_campaign_report, read_flight_runs, write_flight_campaign_report
        from uavlog.report import _pct

        stream = stream or RunStream(archive, reader=read_flight_runs)
        rep = flight_campaign_report(stream, config=config)
        rep["truncated"] = stream.truncated
        paths = write_flight_campaign_report(rep, out_dir, _pct)
    else:
        stream = stream or RunStream(archive)
        rep = campaign_report(stream.facts_or_runs(summaries=summaries), config=config)
        rep["truncated"] = stream.truncated
        paths = write_report(rep, out_dir)
    paths["_report"] = rep
    paths["_stream"] = stream
    return paths


def run(args: argparse.Namespace) -> int:
    check_archive_path(args.archive)
    check_output_dir(args.out or default_report_dir(args.archive), "--out")
    paths = make_report(args.archive, args.out, summaries=not args.no_summaries)
    rep = paths.pop("_report")
    stream = paths.pop("_stream")
    if args.json:
        json.dump(strict_json(rep), sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        from uavlog.flight_campaign import flight_campaign_markdown
        from uavlog.report import _pct, markdown

        sys.stdout.write(flight_campaign_markdown(rep, _pct) if rep.get("kind") == "unknown" else markdown(rep))
        print(f"written: {', '.join(paths.values())}", file=sys.stderr)
    return stream.exit_code()
