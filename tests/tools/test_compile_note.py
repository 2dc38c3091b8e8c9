"""The first-compilation note: read from numba's own cache index, before the work."""

from __future__ import annotations

import os
import subprocess
import sys

from tests.tools.conftest import ROOT

CHECK = "from tools.compile_note import uncached_kernels; print(' '.join(uncached_kernels()))"
COMPILE_ONE = ("import numpy as np; from planners.validate import _rounding_classes as k; "
               "k(np.zeros((1, 2)), np.zeros((1, 1), dtype=np.uint8))")


def _py(code: str, cache: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": cache}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env,
                          timeout=300).stdout.split()


def test_an_empty_cache_lists_every_kernel_and_a_compiled_one_drops_out(tmp_path):
    from tools.compile_note import PLAN_KERNELS

    every = [f"{m}.{f}" for m, f in PLAN_KERNELS]
    assert _py(CHECK, str(tmp_path)) == every
    _py(COMPILE_ONE, str(tmp_path))  # numba compiles it and writes its cache index
    assert _py(CHECK, str(tmp_path)) == [k for k in every if k != "planners.validate._rounding_classes"]


def test_the_note_is_printed_once_and_only_when_something_will_compile(monkeypatch, capsys):
    import tools.compile_note as note

    monkeypatch.setattr(note, "_noted", False)
    monkeypatch.setattr(note, "uncached_kernels", lambda kernels=None: [])
    assert note.note_first_compilation() is False and capsys.readouterr().err == ""
    monkeypatch.setattr(note, "uncached_kernels", lambda kernels=None: ["planners.search_kernel.search"])
    assert note.note_first_compilation() is True
    assert note.note_first_compilation() is False
    assert capsys.readouterr().err.count("compiling the planners with numba") == 1
