"""A wheel built from the tree, installed into a fresh virtual environment, holds and imports every package
of the project (a package missing from pyproject.toml's list would be absent from the wheel)."""

import json
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def run(*args: str, **kwargs) -> subprocess.CompletedProcess:
    out = subprocess.run(args, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL, **kwargs)
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def test_a_wheel_of_the_tree_installs_into_a_fresh_venv_and_imports_every_package(tmp_path):
    # Built from a clean copy of the tracked tree: setuptools' build/ folder would carry files of earlier
    # builds into the wheel. --no-build-isolation: the build uses this environment's setuptools.
    source = tmp_path / "source"
    tracked = run("git", "ls-files", "-z", cwd=ROOT).stdout.split("\0")
    for name in filter(None, tracked):
        if (ROOT / name).is_file() and not name.startswith(("results/", "data/", "studies/")):
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    run(sys.executable, "-m", "pip", "wheel", ".", "--no-deps", "--no-build-isolation", "-w", str(tmp_path / "dist"), cwd=source)
    (wheel,) = (tmp_path / "dist").glob("ae_reorient-*.whl")
    venv = tmp_path / "venv"
    run(sys.executable, "-m", "venv", str(venv))
    python = venv / "bin" / "python"
    run(str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel))
    packages = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    probe = (
        "import importlib, json, sys; "
        f"mods = {{name: importlib.import_module(name).__file__ for name in {packages!r}}}; "
        "print(json.dumps(mods))"
    )
    # The dependencies come from this environment (on the path, after nothing of the project: an editable
    # install's finder is a .pth file, which a PYTHONPATH entry does not run); the project from the wheel.
    env = {"PYTHONPATH": sysconfig.get_paths()["purelib"], "PATH": "/usr/bin:/bin", "MS_SKIP_ASSET_DOWNLOAD_PROMPT": "1"}
    files = json.loads(run(str(python), "-c", probe, cwd=tmp_path, env=env).stdout.splitlines()[-1])
    assert set(files) == set(packages)
    assert all(Path(f).is_relative_to(venv) for f in files.values()), files  # imported from the wheel, not the tree
    installed = Path(files["aer"]).parents[1]
    for folder, package in (("aer", "aer"), ("tasks", "aer_tasks")):
        tree = {Path(n).relative_to(folder) for n in tracked if n.startswith(folder + "/") and n.endswith(".py")}
        assert tree <= {p.relative_to(installed / package) for p in (installed / package).rglob("*.py")}, package
    assert list((installed / "aer_tasks" / "scenes" / "occluded").glob("*.json")), "the shipped scene sets are package data"
