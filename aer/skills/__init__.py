"""Skills: motion planning for the suction Panda and the primitives built on it (push, grasp, reorient + place)."""
