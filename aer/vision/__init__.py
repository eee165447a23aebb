"""Vision: the top camera's depth turned into heightmaps, and the target's 6-DoF pose estimated from it."""
