"""Timing of arm trajectories: the Panda's rated joint limits, and how an mplib plan becomes one joint target
(and one velocity feed-forward) per control step, optionally slowed so the TCP stays under a speed.

mplib parameterises a path time-optimally under joint velocity and acceleration limits (TOPP-RA) and
samples it; :func:`at_control_steps` resamples it on the control clock, :func:`capped_tcp_speed` stretches
it in time where a contact motion (a push, a suction approach) must not go faster than a given TCP speed.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

PANDA_JOINT_SPEED_RAD_S = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
"""The Panda's rated joint velocity limits, joints 1-7, rad/s (Franka datasheet; the URDF's ``velocity``)."""
PANDA_JOINT_ACCEL_RAD_S2 = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
"""The Panda's rated joint acceleration limits, joints 1-7, rad/s^2 (Franka datasheet). mplib's own
defaults are 1 rad/s and 1 rad/s^2 for every joint, far below the robot's rating."""


def at_control_steps(result: dict, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, 7) positions (rad) and velocities (rad/s) of an mplib plan ``result`` at t = dt, 2 dt, ..., its
    duration (the last control step ends there), by linear interpolation between mplib's samples.

    mplib samples its trajectory at ``int(duration / dt)`` points spread over the whole duration (so more
    than ``dt`` apart): played one per control step, a short move ran up to a third faster than its limits.
    """
    times = np.asarray(result["time"], np.float64)
    positions = np.asarray(result["position"], np.float64)
    velocities = np.asarray(result["velocity"], np.float64)
    if len(times) < 2:
        return positions, np.zeros_like(positions)
    at = np.minimum(dt * np.arange(1, int(np.ceil(times[-1] / dt - 1e-9)) + 1), times[-1])
    return _interpolate(at, times, positions), _interpolate(at, times, velocities)


def capped_tcp_speed(result: dict, tcp_position: Callable[[np.ndarray], np.ndarray], max_speed_m_s: float) -> dict:
    """``result`` slowed uniformly in time so that the TCP's speed between samples stays under ``max_speed_m_s``
    (m/s); ``tcp_position`` maps (7,) joint positions to the (3,) TCP position, metres. Unchanged if already slow."""
    times = np.asarray(result["time"], np.float64)
    if len(times) < 2:
        return result
    tcp = np.stack([tcp_position(q) for q in np.asarray(result["position"], np.float64)])
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / np.maximum(np.diff(times), 1e-9)
    stretch = float(speed.max()) / max_speed_m_s
    if stretch <= 1.0:
        return result
    return result | {"time": times * stretch, "velocity": np.asarray(result["velocity"], np.float64) / stretch, "duration": times[-1] * stretch}


def _interpolate(at: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(at, times, values[:, j]) for j in range(values.shape[1])], 1)
