"""An exact restore of the clutter task's simulation: a state dict into a fresh PhysX scene.

Why ``set_state_dict`` alone is not exact: PhysX keeps state that ManiSkill's state dict does not hold
(contact pairs and their caches, friction anchors, sleep and wake counters, the order in which pairs
were found). With ``set_state_dict`` alone the same push from the same saved state differed between
repeats by up to 3.8 visibility points and 6 mm in object positions on YCB piles
(``studies/branching_check/report.md``). Neither putting every body to sleep, parking the objects apart
for a step, removing and re-adding the objects, nor PhysX's enhanced determinism removed it. What does is
a *fresh PhysX scene*: every entity (robot links, objects, table, cameras, lights) is moved, in its
original order, into a new ``sapien.Scene`` with a new ``PhysxCpuSystem`` and the same render system,
then the state dict is set (5-10 ms). Its pushes are bit-identical to rebuilding the whole scene from the
pile's scene file and setting the state dict (about 1 s), in one process and across processes, whatever
ran before. So what happens next depends on the state dict alone: :func:`restore_state` makes the
simulation Markov in it.
"""

from __future__ import annotations

import copy

import torch

from aer_tasks import layout


def restore_state(task, state: dict) -> None:
    """Put ``task`` (a CPU-sim ``AERClutter-v1``) exactly in ``state`` (``task.get_state_dict()``):
    :func:`fresh_physx`, then ``set_state_dict`` of :func:`canonical_state` (``state`` is not modified)."""
    fresh_physx(task)
    task.set_state_dict(canonical_state(task, state))


def canonical_state(task, state: dict) -> dict:
    """A copy of ``state`` with the robot's fixed base at its one pose (``layout.ROBOT_BASE_XYZ``, at rest).

    A set-then-get round trip moves the root by ~1e-8 m each time (float32 through the base link's mass
    frame), and a pile is chaotic enough that such a shift changed a push's visibility gain by 2 points.
    With the base set canonically, every restore of the same state is the same, however often it was
    read back."""
    state = copy.deepcopy(state)
    root = state["articulations"][task.agent.robot.name]
    root[:, :7] = torch.tensor([*layout.ROBOT_BASE_XYZ, 1.0, 0.0, 0.0, 0.0], dtype=root.dtype)
    root[:, 7:13] = 0.0
    return state


def fresh_physx(task) -> None:
    """Move every entity of ``task``'s (CPU, single) scene, in order, into a new ``sapien.Scene`` with a
    new ``PhysxCpuSystem`` (same timestep, the global PhysX config ManiSkill set) and the old render system.

    PhysX state that no state dict holds (contact pairs, caches, friction anchors, sleep state) is gone;
    per-scene ids, segmentation ids and render bodies stay. The caller sets the state dict afterwards
    (poses and velocities are those of the moment of the move). Refused while a hold drive exists.
    """
    import sapien
    from sapien import physx

    if task.scene.gpu_sim_enabled or len(task.scene.sub_scenes) != 1:
        raise NotImplementedError("fresh_physx needs the CPU sim with one scene")
    if task.agent.attached() is not None:
        raise RuntimeError("release the held object before a fresh PhysX scene (its drive is not moved)")
    old = task.scene.sub_scenes[0]
    entities = list(old.entities)
    ids = [e.per_scene_id for e in entities]
    for entity in entities:
        entity.remove_from_scene()
    system = physx.PhysxCpuSystem()
    system.timestep = old.physx_system.timestep
    new = sapien.Scene([system, old.render_system])
    for entity in entities:
        new.add_entity(entity)
    if [e.per_scene_id for e in entities] != ids:
        raise RuntimeError("moving the entities to a fresh PhysX scene changed their per-scene ids")
    task.scene.sub_scenes[0] = new
    task.scene.px = system
