"""numba's cache of ``planners`` is dropped when any of its source files changes (``planners.compile_lock``)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

from tests.tools.conftest import ROOT

#: Plan once (the search loads from the cache or compiles) and print the search kernel's cache hits and misses.
HITS = """
import json
from planners import Environment, plan
from planners import search_kernel as k
plan(Environment.random(20, 1, keep_clear=((1, 1), (18, 18))), (1, 1), (18, 18), algorithm="a_star")
st = k._search_a_star_node.stats
print(json.dumps([sum(st.cache_hits.values()), sum(st.cache_misses.values())]))
"""


def test_an_edit_of_another_planners_file_drops_the_cached_kernels(tmp_path):
    # numba checks a cached kernel against its own file's stamp only: the search kernel
    # (search_kernel.py) calls the line of sight and the cost helpers of other files, so an
    # edit there alone left it loading its old machine code. Here the edit is a comment in
    # grid.py, a file without kernels: the search must compile again all the same, and
    # load from the cache once more when nothing changes.
    shutil.copytree(ROOT / "planners", tmp_path / "pkg" / "planners", ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "pkg"), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def hits_misses():
        out = subprocess.run([sys.executable, "-c", HITS], capture_output=True, text=True, check=True, env=env,
                             cwd=tmp_path, timeout=600).stdout
        return json.loads(out.splitlines()[-1])

    assert hits_misses() == [0, 1]  # compiled
    assert hits_misses() == [1, 0]  # loaded
    with open(tmp_path / "pkg" / "planners" / "grid.py", "a") as f:
        f.write("\n# an edit\n")
    assert hits_misses() == [0, 1]  # compiled again
    assert hits_misses() == [1, 0]
