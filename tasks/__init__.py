"""ae-reorient's ManiSkill side, imported as ``aer_tasks``: the suction Panda, the clutter task, scene
files and visibility. Depends on ManiSkill only, so the task needs none of the RL stack.

As with ``import mani_skill.envs``, importing :mod:`aer_tasks.envs` registers the agent
(``panda_suction``) and the task (``AERClutter-v1``)::

    import gymnasium as gym
    import aer_tasks.envs

    env = gym.make("AERClutter-v1")

This package's own ``__init__`` stays light (no ManiSkill import), so the checks in
:mod:`aer_tasks.system_checks` can run in about a second, before anything heavy is loaded. It points
``MS_ASSET_DIR`` at a YCB set the asset search finds (unless set already) before any submodule imports
ManiSkill, which reads it once, at import.
"""

import os as _os

from aer_tasks import system_checks as _checks
from aer_tasks.objects import DEFAULT_MODEL_IDS as _MODEL_IDS

_os.environ.setdefault("MS_SKIP_ASSET_DOWNLOAD_PROMPT", "1")
if "MS_ASSET_DIR" not in _os.environ and (_found := _checks.find_asset_dir(_MODEL_IDS)) is not None:
    _os.environ["MS_ASSET_DIR"] = str(_found)
