"""Registers ae-reorient's agent and task with ManiSkill (``import aer_tasks.envs``)."""

from aer_tasks.agent import PandaSuction, SuctionConfig  # registers panda_suction
from aer_tasks.clutter import TASK_ID, ClutterConfig, ClutterEnv  # registers AERClutter-v1

__all__ = ["TASK_ID", "ClutterConfig", "ClutterEnv", "PandaSuction", "SuctionConfig"]
