"""Where an episode lost its target, from its record (``aer.evaluation.runner``): before the grasp, or
after it, and then how (:func:`place_loss`). Table 1's loss section and the place-chain report
(:mod:`studies.place_chain.study`) name losses so.

A target released but outside the task's 2 cm / 15 deg ('placed_off_goal') is named by how it missed:
turned more than 135 deg (upside down, or a front/back turn of a near-symmetric object), tilted (more
than 15 deg), or off the goal (more than 2 cm away); one whose grasp-time estimate stayed in doubt says
so. Records made before the goal error had its own fields carry it in their reason text ("goal error
0.146 m, 91.7 deg"), read from there.
"""

from __future__ import annotations

import re

_GOAL_ERROR = re.compile(r"goal error ([0-9.]+) m, ([0-9.]+) deg")


def place_loss(record: dict) -> str:
    """Why a grasped target was not placed: the place status, or for 'placed_off_goal' how it missed."""
    status = record.get("place_status") or "not_placed"
    if status != "placed_off_goal":
        return status
    distance, angle = record.get("goal_distance_m"), record.get("goal_angle_deg")
    if distance is None:
        distance, angle = (float(v) for v in _GOAL_ERROR.search(record["failure_reason"]).groups())
    doubt = " (estimate in doubt, undecided)" if record.get("pose_appearance") == "ambiguous" else ""
    if angle > 135:
        return "placed turned > 135 deg" + doubt
    if angle > 15:
        return "placed tilted" + doubt
    return "placed off the goal (> 2 cm)" if distance > 0.02 else "placed_off_goal"
