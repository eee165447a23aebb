"""Registers ae-reorient's agent and task with ManiSkill (``import aer_tasks.envs``).

Before ManiSkill is imported, ``MS_ASSET_DIR`` is pointed at a YCB set found by the asset check's search
(unless it is set already): ManiSkill reads it once, at import.
"""

import os

from aer_tasks import preflight
from aer_tasks.objects import DEFAULT_MODEL_IDS

os.environ.setdefault("MS_SKIP_ASSET_DOWNLOAD_PROMPT", "1")
if "MS_ASSET_DIR" not in os.environ and (_found := preflight.find_asset_dir(DEFAULT_MODEL_IDS)) is not None:
    os.environ["MS_ASSET_DIR"] = str(_found)

from aer_tasks.agent import PandaSuction, SuctionConfig  # noqa: E402  (after MS_ASSET_DIR; registers panda_suction)
from aer_tasks.clutter import TASK_ID, ClutterConfig, ClutterEnv  # noqa: E402  (registers AERClutter-v1)

__all__ = ["TASK_ID", "ClutterConfig", "ClutterEnv", "PandaSuction", "SuctionConfig"]
