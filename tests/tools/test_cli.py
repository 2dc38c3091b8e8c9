"""The ``uavplan`` entry point: its command list, --version, errors module, a closed stdout."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib.metadata import version

import pytest

import tools.cli
from tests.tools.conftest import ROOT
from tools import errors


def test_every_command_module_is_registered_once_in_the_explicit_list():
    mods = sorted(p.stem for p in (ROOT / "tools").glob("*_cmd.py"))
    assert sorted(m.__name__.removeprefix("tools.") for m in tools.cli.COMMANDS) == mods
    sub = next(a for a in tools.cli.build_parser()._actions if a.dest == "command")
    assert list(sub.choices) == [m.COMMAND for m in tools.cli.COMMANDS]
    assert sub.choices["plan"].description == tools.cli.plan_cmd.HELP  # one copy of plan's help


def test_version(cli):
    r = cli("--version")
    assert (r.returncode, r.stdout, r.stderr) == (0, f"uavplan {version('uavplan')}\n", "")


def test_usage_errors_of_python_m_tools_cli_are_one_line(cli, tmp_path):
    # run as __main__: the UsageError the commands raise is the one main() catches (tools.errors)
    r = cli("plan", "--no-record", "--size", "2", cwd=tmp_path)
    assert (r.returncode, r.stderr) == (errors.EXIT_USAGE, "uavplan plan: error: --size: must be at least 3, got 2\n")


def test_a_closed_stdout_ends_quietly_with_0(tmp_path):
    """`uavplan ... | head` ended with "error: cannot use: Broken pipe", exit 2."""
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the command writes its result
    try:
        r = subprocess.run([sys.executable, "-m", "tools.cli", "plan", "--no-record", "--no-trace"], stdout=write,
                           stderr=subprocess.PIPE, text=True, cwd=tmp_path, timeout=300,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
    finally:
        os.close(write)
    assert (r.returncode, r.stderr) == (errors.EXIT_OK, "")


@pytest.mark.parametrize("name, code", [("EXIT_OK", 0), ("EXIT_FAILURE", 1), ("EXIT_USAGE", 2), ("EXIT_DATA_LOSS", 3),
                                        ("EXIT_INTERRUPTED", 130)])
def test_exit_codes_are_the_documented_ones(name, code):
    assert getattr(errors, name) == code
    assert f"| {code} |" in (ROOT / "docs" / "tools.md").read_text()


def test_ctrl_c_inside_a_kernel_is_reported_as_an_interrupt_not_a_traceback(monkeypatch, capsys):
    """Ctrl-C in a compiled kernel surfaces as a SystemError with the interrupt down its chain
    (tests/uavlog/test_campaign.py has the chain as it was seen): exit 130 and one line, as for a
    plain KeyboardInterrupt; a SystemError of any other cause still propagates."""
    from tests.uavlog.test_campaign import _kernel_interrupt

    def run(args):
        raise _kernel_interrupt()

    monkeypatch.setattr(tools.cli.plan_cmd, "run", run)
    assert tools.cli.main(["plan", "--no-record"]) == tools.cli.EXIT_INTERRUPTED == 130
    assert capsys.readouterr().err == "uavplan plan: interrupted\n"

    def fails(args):
        raise SystemError("something else")

    monkeypatch.setattr(tools.cli.plan_cmd, "run", fails)
    with pytest.raises(SystemError, match="something else"):
        tools.cli.main(["plan", "--no-record"])
