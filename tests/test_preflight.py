"""Bad machines stop the demo before any work (nothing written) with a message that names the fix."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from aer_tasks import system_checks as checks
from aer_tasks.objects import DEFAULT_MODEL_IDS

ROOT = Path(__file__).resolve().parents[1]


def run_demo(tmp_path, **env_changes):
    env = dict(os.environ, **env_changes)
    return subprocess.run(
        [sys.executable, "scripts/demo.py", "--runs-root", str(tmp_path / "runs")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )


@pytest.mark.slow
def test_missing_vulkan_driver_stops_the_demo_before_any_work_with_the_fix(tmp_path):
    out = run_demo(tmp_path, VK_ICD_FILENAMES=str(tmp_path / "missing_icd.json"))
    assert out.returncode != 0
    assert "VK_ICD_FILENAMES points at a missing file" in out.stderr
    assert "unset VK_ICD_FILENAMES" in out.stderr and "lvp_icd.json" in out.stderr
    assert not (tmp_path / "runs").exists(), "nothing may be written before the check"


@pytest.mark.slow
def test_missing_assets_stop_the_demo_before_any_work_with_the_fix(tmp_path):
    empty = tmp_path / "empty_assets"
    empty.mkdir()
    out = run_demo(tmp_path, MS_ASSET_DIR=str(empty))
    assert out.returncode != 0
    assert "python -m mani_skill.utils.download_asset ycb" in out.stderr
    assert "MS_ASSET_DIR" in out.stderr and str(empty) in out.stderr
    assert not (tmp_path / "runs").exists()


def test_asset_search_reports_missing_models(tmp_path):
    assert checks.missing_ycb_models(tmp_path, DEFAULT_MODEL_IDS) == ["info_pick_v0.json"]
    found = checks.find_asset_dir(DEFAULT_MODEL_IDS)
    assert found is not None and not checks.missing_ycb_models(found, DEFAULT_MODEL_IDS)
    assert checks.missing_ycb_models(found, ("999_not_a_model",)) == ["999_not_a_model"]


def test_working_renderer_is_found():
    report = checks.ensure_renderer()
    assert report.device
