"""Every script refuses to run from anywhere but the repository root (its default paths are relative to
it), at once, with a message naming the root (aer.preflight.require_repo_root)."""

import ast
import runpy
import subprocess
import sys

import pytest

from aer.preflight import REPO_ROOT, require_repo_root

SCRIPTS = sorted((REPO_ROOT / "scripts").glob("*.py"))
MESSAGE = f"error: run the scripts from the repository root {REPO_ROOT}"


def checks_the_root_first(script) -> bool:
    """Whether the script's ``if __name__ == "__main__":`` block starts with ``require_repo_root()``."""
    for node in ast.parse(script.read_text()).body:
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
            first = node.body[0]
            return isinstance(first, ast.Expr) and ast.unparse(first.value) == "require_repo_root()"
    return False


def test_the_check_passes_at_the_root_and_names_the_root_elsewhere(tmp_path, capsys):
    require_repo_root(REPO_ROOT)
    with pytest.raises(SystemExit) as stop:
        require_repo_root(tmp_path)
    assert stop.value.code == 2 and MESSAGE in capsys.readouterr().err


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_script_refuses_another_working_directory_before_parsing_its_flags(script, tmp_path, monkeypatch, capsys):
    assert checks_the_root_first(script), f"{script.name}: start its __main__ block with require_repo_root()"
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [str(script), "--help"])  # --help would exit 0 had the check not stopped it
    with pytest.raises(SystemExit) as stop:
        runpy.run_path(str(script), run_name="__main__")
    assert stop.value.code == 2 and MESSAGE in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("script", ["evaluate.py", "policy_push.py", "make_table.py"])
def test_a_script_started_from_elsewhere_stops_before_any_work(script, tmp_path):
    done = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / script)], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and MESSAGE in done.stderr, done.stderr[-2000:]
    assert not any(tmp_path.iterdir())  # nothing written
