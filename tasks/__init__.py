"""ae-reorient's ManiSkill side, imported as ``aer_tasks``: the suction Panda, the clutter task, scene
files and visibility. Depends on ManiSkill only, so ``gym.make("AERClutter-v1")`` needs no RL stack.

Importing it points ``MS_ASSET_DIR`` at a YCB set it can find (unless set already) before ManiSkill is
imported, then registers the agent and the task.
"""

import os

from aer_tasks import preflight
from aer_tasks.objects import DEFAULT_MODEL_IDS

os.environ.setdefault("MS_SKIP_ASSET_DOWNLOAD_PROMPT", "1")
if "MS_ASSET_DIR" not in os.environ and (_found := preflight.find_asset_dir(DEFAULT_MODEL_IDS)) is not None:
    os.environ["MS_ASSET_DIR"] = str(_found)

from aer_tasks import agent  # noqa: E402,F401  (registers panda_suction)
from aer_tasks.clutter import TASK_ID, ClutterConfig, ClutterEnv  # noqa: E402  (after MS_ASSET_DIR)

__all__ = ["TASK_ID", "ClutterConfig", "ClutterEnv", "preflight"]
