"""ae-reorient's ManiSkill side, imported as ``aer_tasks``: the suction Panda, the clutter task, scene
files and visibility. Depends on ManiSkill only, so the task needs none of the RL stack.

As with ``import mani_skill.envs``, importing :mod:`aer_tasks.envs` registers the agent
(``panda_suction``) and the task (``AERClutter-v1``)::

    import gymnasium as gym
    import aer_tasks.envs

    env = gym.make("AERClutter-v1")

This package's own ``__init__`` stays light (no ManiSkill import), so the checks in
:mod:`aer_tasks.preflight` can run in about a second, before anything heavy is loaded.
"""
