"""Shared fixtures. Importing aer_tasks first points MS_ASSET_DIR at a YCB set it finds."""

import aer_tasks.envs  # noqa: F401  (sets MS_ASSET_DIR before mani_skill is imported; registers the task)
