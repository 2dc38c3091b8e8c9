"""benchmarks.fresh times its fresh processes as a README install has them: the packages it hides."""

from __future__ import annotations

import subprocess
import sys

from benchmarks import fresh


def test_the_readme_install_closure_follows_the_extras_it_names():
    closure = fresh._installed_closure("uavplan", ("test",))
    assert closure is not None
    assert {"numpy", "numba", "llvmlite", "shapely", "rerun-sdk", "mcap", "pytest", "hypothesis"} <= closure
    # the bench extra is not the README's, nor are packages no requirement names
    assert "pathplanning" not in closure and "python-motion-planning" not in closure
    assert fresh._installed_closure("uavplan", ()) < closure  # the test extra adds pytest and the rest
    assert "pytest" not in fresh._installed_closure("uavplan", ())


def test_only_packages_outside_the_readme_install_are_hidden(monkeypatch):
    monkeypatch.setattr(fresh, "OPTIONAL_IMPORTS", ("numpy", "scipy", "no_such_package_xyz"))
    hidden = fresh.readme_hidden()
    assert "numpy" not in hidden  # a requirement: never hidden
    assert "no_such_package_xyz" not in hidden  # not installed: nothing to hide
    try:
        import scipy  # noqa: F401
    except ImportError:
        assert hidden == ()
    else:  # this venv holds it (the bench extra), the README install does not
        assert hidden == ("scipy",)


def test_a_hidden_package_fails_to_import_in_the_process_and_its_children(tmp_path):
    env = fresh._child_env(fresh._hiding(("json",), str(tmp_path)))  # json: a module every Python has
    code = ("import subprocess, sys\n"
            "def probe():\n"
            "    try:\n        import json\n    except ImportError:\n        return 'hidden'\n    return 'there'\n"
            "print(probe(), subprocess.run([sys.executable, '-c', 'import importlib.util; import sys;"
            " print(\"hidden\" if sys.modules.get(\"json\", 1) is None else \"there\")'],"
            " capture_output=True, text=True).stdout.strip())\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["hidden", "hidden"], out.stderr[-2000:]
    plain = subprocess.run([sys.executable, "-c", "import json; print('there')"], capture_output=True, text=True)
    assert plain.stdout.strip() == "there"
