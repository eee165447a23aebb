"""Seeding of the motion planner's random sources (mplib's IK restarts and OMPL's RRT sampler), so that the
same scene gives the same plans, and so the same episode, from one run to the next."""

from __future__ import annotations

import functools

__all__ = ["seed_planner_rng"]


def seed_planner_rng(seed: int) -> None:
    """Seed the planner's two random sources: the C library's ``rand()``, from which mplib's IK
    (pinocchio's random configurations) draws its restarts, and OMPL's seed generator, from which each
    RRT-Connect query's sampler takes its seed (OMPL seeds it from the clock otherwise). Unseeded, the same
    scene gives other plans, and so other episodes, from one run to the next."""
    import ctypes

    ctypes.CDLL(None).srand(ctypes.c_uint(seed % 2**32))
    _ompl_library().ompl_set_seed(ctypes.c_ulong(seed % 2**32 or 1))  # OMPL refuses 0


@functools.cache
def _ompl_library():
    """mplib's bundled OMPL (found and loaded once per process), with ``ompl::RNG::setSeed(std::uint_fast32_t)`` bound as ``ompl_set_seed``."""
    import ctypes
    from pathlib import Path

    import mplib

    [path] = (Path(mplib.__file__).parent.parent / "mplib.libs").glob("libompl-*.so*")
    library = ctypes.CDLL(str(path))
    library.ompl_set_seed = library._ZN4ompl3RNG7setSeedEm
    library.ompl_set_seed.argtypes, library.ompl_set_seed.restype = [ctypes.c_ulong], None
    return library
