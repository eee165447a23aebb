"""Checks that run before anything long: the YCB assets and the Vulkan renderer.

Both fail fast (seconds) with a message that names the fix. Nothing here imports ManiSkill or SAPIEN in
this process: ManiSkill reads ``MS_ASSET_DIR`` once, at import time, so :func:`ensure_assets` must run
first, and a broken Vulkan driver can crash a process, so the renderer is probed in a child process.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

YCB_DIR = Path("data/assets/mani_skill2_ycb")
"""Where ManiSkill keeps the YCB set, relative to ``MS_ASSET_DIR``."""

DOWNLOAD_COMMAND = "python -m mani_skill.utils.download_asset ycb"
LAVAPIPE_ICD = Path("/usr/share/vulkan/icd.d/lvp_icd.json")
"""Mesa's CPU Vulkan driver (lavapipe) ICD as Mesa >= 24 names it."""

_RENDER_PROBE = """
import sapien
system = sapien.render.RenderSystem()
print("DEVICE", system.device.name)
"""


class PreflightError(RuntimeError):
    """The machine is not ready: the message says what is missing and the command that fixes it."""


def _search_roots() -> list[tuple[str, Path]]:
    """Candidate ``MS_ASSET_DIR`` folders in the documented order."""
    roots = []
    if os.environ.get("MS_ASSET_DIR"):
        roots.append(("$MS_ASSET_DIR", Path(os.environ["MS_ASSET_DIR"]).expanduser()))
        return roots  # an explicit choice is never overridden by a guess
    checkout = Path(__file__).resolve().parents[1]
    for base in dict.fromkeys([checkout, Path.cwd()]):
        roots.append(("../shared/maniskill beside the checkout", (base.parent / "shared" / "maniskill").resolve()))
    roots.append(("~/.maniskill", Path.home() / ".maniskill"))
    return roots


def missing_ycb_models(root: Path, model_ids: tuple[str, ...]) -> list[str]:
    """The ``model_ids`` (plus the index file) absent from the YCB set under ``root``."""
    info = root / YCB_DIR / "info_pick_v0.json"
    if not info.is_file():
        return ["info_pick_v0.json"]
    try:
        known = json.loads(info.read_text())
    except (OSError, json.JSONDecodeError):
        return ["info_pick_v0.json (unreadable)"]
    return [m for m in model_ids if m not in known or not (root / YCB_DIR / "models" / m).is_dir()]


def find_asset_dir(model_ids: tuple[str, ...]) -> Path | None:
    """The first candidate folder that holds every model in ``model_ids``, or None."""
    for _, root in _search_roots():
        if not missing_ycb_models(root, model_ids):
            return root
    return None


def ensure_assets(model_ids: tuple[str, ...], *, allow_download: bool = True) -> Path:
    """Make sure ManiSkill will find the YCB models ``model_ids``; set ``MS_ASSET_DIR``; return it.

    Search order: ``$MS_ASSET_DIR``; ``../shared/maniskill`` beside the checkout; ``~/.maniskill``. If
    none holds the set, try ManiSkill's own download (non-interactive) into the first candidate, and stop
    with :class:`PreflightError` naming the fix if that is impossible. Must run before ``import mani_skill``
    (ManiSkill reads ``MS_ASSET_DIR`` at import); raises if ManiSkill is already imported with another one.
    """
    os.environ.setdefault("MS_SKIP_ASSET_DOWNLOAD_PROMPT", "1")
    root = find_asset_dir(model_ids)
    if root is None and allow_download:
        target = _search_roots()[0][1] if os.environ.get("MS_ASSET_DIR") else Path.home() / ".maniskill"
        if _download_ycb(target) and not missing_ycb_models(target, model_ids):
            root = target
    if root is None:
        tried = "\n".join(
            f"  {label}: {path} (missing: {', '.join(missing_ycb_models(path, model_ids)[:3])})"
            for label, path in _search_roots()
        )
        raise PreflightError(
            "YCB object models not found. Looked in:\n"
            f"{tried}\n"
            "Fix: download them with\n"
            f"  {DOWNLOAD_COMMAND}\n"
            "or point MS_ASSET_DIR at a folder that holds data/assets/mani_skill2_ycb/, e.g.\n"
            "  export MS_ASSET_DIR=$(realpath ../shared/maniskill)\n"
            "(or use the proxy object set, `asset_set: proxy`, which needs no files)."
        )
    _point_maniskill_at(root)
    return root


def _point_maniskill_at(root: Path) -> None:
    current = os.environ.get("MS_ASSET_DIR")
    if "mani_skill" in sys.modules and (current is None or Path(current).resolve() != root.resolve()):
        import mani_skill

        if Path(mani_skill.ASSET_DIR).resolve() != (root / "data").resolve():
            raise PreflightError(
                f"mani_skill was imported before the asset check, with assets at {mani_skill.ASSET_DIR}; "
                f"the YCB set is at {root}. Fix: export MS_ASSET_DIR={root} before starting Python, or "
                "import aer_tasks.envs before mani_skill."
            )
    os.environ["MS_ASSET_DIR"] = str(root)


def _download_ycb(target: Path) -> bool:
    """Try ManiSkill's YCB download into ``target``; False at once when its host is unreachable."""
    host = "huggingface.co"
    try:
        socket.create_connection((host, 443), timeout=3).close()
    except OSError:
        return False
    print(f"[aer] YCB models not found; downloading them into {target} with ManiSkill ...", file=sys.stderr)
    env = dict(os.environ, MS_ASSET_DIR=str(target), MS_SKIP_ASSET_DOWNLOAD_PROMPT="1")
    cmd = [sys.executable, "-m", "mani_skill.utils.download_asset", "ycb", "-y"]
    return subprocess.run(cmd, env=env, stdin=subprocess.DEVNULL).returncode == 0


@dataclass(frozen=True)
class RendererReport:
    """What :func:`ensure_renderer` found."""

    device: str
    """Name of the Vulkan device SAPIEN renders on (e.g. ``llvmpipe ...`` for Mesa's CPU driver)."""
    icd: str | None
    """``VK_ICD_FILENAMES`` in force, or None when the Vulkan loader picks the driver itself."""


def _probe_renderer(env: dict[str, str], timeout_s: float) -> tuple[bool, str]:
    try:
        out = subprocess.run(
            [sys.executable, "-c", _RENDER_PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout_s,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        return False, f"creating a render device took longer than {timeout_s:.0f} s"
    text = out.stdout + out.stderr
    for line in out.stdout.splitlines():
        if line.startswith("DEVICE "):
            return True, line[len("DEVICE ") :]
    return False, text.strip().splitlines()[-1] if text.strip() else f"exit code {out.returncode}"


def ensure_renderer(timeout_s: float = 8.0) -> RendererReport:
    """Check that SAPIEN can create a Vulkan render device, in a child process; fix the env if it can.

    A user-set ``VK_ICD_FILENAMES`` is respected. Otherwise the Vulkan loader chooses (so a machine with
    an NVIDIA driver keeps using its GPU); if that fails and Mesa's lavapipe is installed,
    ``VK_ICD_FILENAMES`` is pointed at it for this process and its children. Raises
    :class:`PreflightError` with the fix when no driver works.
    """
    user_icd = os.environ.get("VK_ICD_FILENAMES")
    if user_icd:
        missing = [p for p in user_icd.split(os.pathsep) if p and not Path(p).is_file()]
        if missing:
            raise PreflightError(
                f"VK_ICD_FILENAMES points at a missing file: {', '.join(missing)}.\n"
                f"Fix: `unset VK_ICD_FILENAMES` (the Vulkan loader then finds the installed driver), or point "
                f"it at an existing ICD, e.g. export VK_ICD_FILENAMES={LAVAPIPE_ICD}"
            )
    ok, detail = _probe_renderer(dict(os.environ), timeout_s)
    if ok:
        return RendererReport(device=detail, icd=user_icd)
    if not user_icd and LAVAPIPE_ICD.is_file():
        env = dict(os.environ, VK_ICD_FILENAMES=str(LAVAPIPE_ICD))
        ok, lvp_detail = _probe_renderer(env, timeout_s)
        if ok:
            os.environ["VK_ICD_FILENAMES"] = str(LAVAPIPE_ICD)
            return RendererReport(device=lvp_detail, icd=str(LAVAPIPE_ICD))
        detail = lvp_detail
    raise PreflightError(_renderer_fix(detail))


def _renderer_fix(detail: str) -> str:
    return (
        f"SAPIEN cannot create a Vulkan render device: {detail}\n"
        "Fix (Debian 12, no GPU): Mesa's CPU driver lavapipe >= 24 from bookworm-backports (the stock 22.3 lacks\n"
        "descriptorBindingPartiallyBound):\n"
        "  echo 'deb http://deb.debian.org/debian bookworm-backports main' | sudo tee /etc/apt/sources.list.d/backports.list\n"
        "  sudo apt-get update && sudo apt-get install -y -t bookworm-backports mesa-vulkan-drivers libvulkan1\n"
        f"  export VK_ICD_FILENAMES={LAVAPIPE_ICD}   # only if no GPU driver works\n"
        "Ubuntu 24.04+: sudo apt-get install -y mesa-vulkan-drivers libvulkan1. "
        "With an NVIDIA GPU: install its driver and leave VK_ICD_FILENAMES unset.\n"
        "`make setup` does this for you when run as root on Debian/Ubuntu."
    )
