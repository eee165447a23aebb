"""ae-reorient: the AE-Reorient method (perception, skills, TorchRL env, FCN policy, DQN, evaluation).

Importing ``aer_tasks`` first (light) points ``MS_ASSET_DIR`` at the YCB set before any module here
imports ManiSkill.
"""

import aer_tasks  # noqa: F401
