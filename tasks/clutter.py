"""The clutter task ``AERClutter-v1``: find, expose, grasp, reorient and place a target in a dense pile.

Importing this module registers the task with ManiSkill; ``gym.make("AERClutter-v1")`` needs nothing of
the RL stack. Its settings are :class:`~aer_tasks.clutter_config.ClutterConfig` (importable from here too),
its camera :mod:`aer_tasks.camera`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.building import actors
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs import Actor, Pose

from aer_tasks import layout
from aer_tasks.camera import TOP_CAMERA, top_camera_pose, top_pinhole
from aer_tasks.clutter_config import ClutterConfig
from aer_tasks.objects import NON_TARGET_MODEL_IDS, bbox_min_max, build_object, yaw_symmetry
from aer_tasks.poses import sim_quat_to_rotation, yaw_quat
from aer_tasks.scene_file import SceneSpec, load_scene
from aer_tasks.visibility import PinholeCamera, VisibilityCamera, VisibilityReading

__all__ = ["MAX_SANE_SPEED_M_S", "TASK_ID", "THROUGH_TABLE_M", "ClutterConfig", "ClutterEnv", "SceneGenerationError"]

TASK_ID = "AERClutter-v1"
"""The task's registered id (``gym.make(TASK_ID)``)."""

MAX_SANE_SPEED_M_S = 5.0
"""An object faster than this (a 1.3 m fall reaches 5 m/s; pushes move at < 0.5 m/s) is a physics blow-up."""
THROUGH_TABLE_M = 0.02
"""An object's origin this far below the table top, inside its footprint, has gone through it, metres."""


class SceneGenerationError(RuntimeError):
    """No pile met the configuration (e.g. the target visibility band) within the allowed attempts."""


@register_env(TASK_ID, max_episode_steps=20_000)
class ClutterEnv(BaseEnv):
    """**Task Description:**
    A Franka Panda with a suction cup faces a dense pile of YCB objects on a table. One object is the
    target. The robot must expose it (pushing the clutter), grasp it by suction, and put it down at the
    goal pad in the goal pose: its canonical upright orientation turned by the goal yaw.

    **Randomizations:**
    - ``num_objects`` classes drawn with replacement from ``model_ids`` (the scene is rebuilt each reset)
    - each object dropped in random order, in free fall, from a uniform xy over the pile area and a
      uniformly random orientation (uniform on SO(3)); physics runs until everything rests before the next
      drop; an object that ends outside the workspace is dropped again
    - the target: uniform among the non-wood-block objects whose visibility is in ``target_visibility_range``
    - the goal yaw, if ``goal_yaw`` is None

    **Success Conditions:**
    - the target rests (not held, speed < 5 cm/s) within ``success_distance`` and ``success_angle_deg`` of
      the goal pose; a turn about the vertical that maps the mesh onto itself (a box by 180 deg; the shared
      set's spoutless mustard bottle too, measured by ``aer_tasks.objects.yaw_symmetry``) counts
      as the same pose. ``fail``: the target left the table.

    Reset options: ``{"scene": path | dict}`` rebuilds a saved scene file exactly instead of sampling one.
    ``info["target_visibility"]`` is reported every step.
    """

    SUPPORTED_ROBOTS = ["panda_suction"]
    SUPPORTED_REWARD_MODES = ["none"]

    def __init__(self, *args, robot_uids="panda_suction", config: ClutterConfig | None = None, **kwargs):
        names = {f.name for f in dataclasses.fields(ClutterConfig)}
        task_kwargs = {k: kwargs.pop(k) for k in list(kwargs) if k in names}
        self.config = dataclasses.replace(config or ClutterConfig(), **task_kwargs)
        if kwargs.get("num_envs", 1) != 1:
            raise ValueError(f"{TASK_ID} runs on the CPU sim with num_envs=1; use one process per env")
        kwargs.setdefault("obs_mode", "rgb+depth+segmentation")
        kwargs.setdefault("reward_mode", "none")
        kwargs.setdefault("sim_backend", "physx_cpu")
        kwargs.setdefault("render_backend", "cpu")
        self.scene_spec: SceneSpec | None = None
        self._constructed = False  # ManiSkill's constructor resets once (seed 2022): no episode is drawn from that pile
        super().__init__(*args, robot_uids=robot_uids, reconfiguration_freq=1, **kwargs)
        self._constructed = True

    # ---------------------------------------------------------------- cameras
    @property
    def top_camera(self) -> PinholeCamera:
        """The top camera's intrinsics and extrinsics (OpenCV convention)."""
        return top_pinhole(self.config.camera_width, self.config.camera_height)

    @property
    def _default_sensor_configs(self):
        cam = self.top_camera
        return [
            CameraConfig(
                TOP_CAMERA,
                pose=top_camera_pose(),
                width=cam.width,
                height=cam.height,
                intrinsic=cam.intrinsic,
                near=0.05,
                far=3.0,
            )
        ]

    @property
    def _default_human_render_camera_configs(self):
        pose = sapien_utils.look_at([1.1, -0.8, 0.8], [0.38, -0.2, 0.1])
        return CameraConfig("render_camera", pose=pose, width=640, height=480, fov=0.9, near=0.05, far=10)

    # ---------------------------------------------------------------- scene
    def _load_agent(self, options: dict):
        super()._load_agent(options, sapien.Pose(p=list(layout.ROBOT_BASE_XYZ)))
        self.agent.configure_suction(self.config.suction)

    def _load_scene(self, options: dict):
        self._build_table_and_pad()
        self.scene_spec = load_scene(options["scene"]) if "scene" in options else None
        if self.scene_spec is not None:
            model_ids = self.scene_spec.model_ids
            self._asset_set = self.scene_spec.asset_set
        else:
            rng = self._batched_episode_rng[0]
            model_ids = tuple(self.config.model_ids[i] for i in rng.randint(0, len(self.config.model_ids), self.config.num_objects))
            self._asset_set = self.config.asset_set
        self.model_ids = model_ids
        self.objects: list[Actor] = [
            build_object(self.scene, m, self._asset_set, f"obj_{i:02d}", _parking_pose(i))
            for i, m in enumerate(model_ids)
        ]
        self._bbox = [bbox_min_max(m, self._asset_set) for m in model_ids]
        self._radius = np.array([np.linalg.norm(hi - lo) / 2 for lo, hi in self._bbox])

    def _build_table_and_pad(self):
        self.table = actors.build_box(
            self.scene,
            half_sizes=list(layout.TABLE_HALF_SIZE),
            color=[0.82, 0.80, 0.76, 1.0],
            name="table",
            body_type="static",
            initial_pose=sapien.Pose(p=[*layout.TABLE_CENTER_XY, -layout.TABLE_HALF_SIZE[2]]),
        )
        self.floor = actors.build_box(
            self.scene,
            half_sizes=[20.0, 20.0, 0.05],
            color=[0.3, 0.3, 0.3, 1.0],
            name="floor",
            body_type="static",
            initial_pose=sapien.Pose(p=[0.0, 0.0, layout.FLOOR_Z - 0.05]),
        )
        self.goal_pad = actors.build_box(
            self.scene,
            half_sizes=[0.07, 0.07, 0.0004],
            color=[0.2, 0.75, 0.3, 1.0],
            name="goal_pad",
            body_type="kinematic",
            add_collision=False,
            initial_pose=sapien.Pose(p=[*self.config.goal_xy, 0.0004]),
        )

    def _after_reconfigure(self, options: dict):
        sub_scene = self.scene.sub_scenes[0]
        self._visibility_camera = VisibilityCamera(sub_scene, self.top_camera, top_camera_pose().sp, self.config.visibility_tile)
        self._visibility_cache: tuple[bytes, VisibilityReading] | None = None

    # ---------------------------------------------------------------- episode
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        self._hold_robot_still()
        if self.scene_spec is not None:
            self._apply_spec(self.scene_spec)
            return
        rng = self._batched_episode_rng[0]
        low, high = self.config.target_visibility_range
        for _ in range(self.config.max_scene_attempts):
            if not self._drop_pile(rng):
                continue
            eligible = [i for i, m in enumerate(self.model_ids) if m not in NON_TARGET_MODEL_IDS]
            readings = self._measure(eligible)
            candidates = [i for i, r in zip(eligible, readings) if low <= r.visibility <= high]
            if candidates:
                self.target_index = int(candidates[rng.randint(len(candidates))])
                break
        else:
            if self._constructed:
                raise SceneGenerationError(
                    f"no pile in {self.config.max_scene_attempts} attempts had a target with visibility in "
                    f"[{low}, {high}]: widen target_visibility_range or raise max_scene_attempts"
                )
            # the constructor's own reset: any target will do, so that a narrow band fails at the reset asked
            # for (make_scenes skips such seeds), not at gym.make whatever the seed
            self.target_index = next(i for i, m in enumerate(self.model_ids) if m not in NON_TARGET_MODEL_IDS)
        yaw = self.config.goal_yaw if self.config.goal_yaw is not None else float(rng.uniform(0, 2 * np.pi))
        self.goal_xy, self.goal_yaw = tuple(self.config.goal_xy), yaw
        self._place_goal_pad()

    def _hold_robot_still(self):
        """Put the arm in its observe pose with matching drive targets (controllers reset after this)."""
        if self.agent is None:
            return
        qpos = self.agent.keyframes["observe"].qpos
        self.agent.robot.set_pose(sapien.Pose(p=list(layout.ROBOT_BASE_XYZ)))
        self.agent.reset(qpos)
        self.agent.robot.set_joint_drive_targets(torch.as_tensor(qpos, dtype=torch.float32)[None], self.agent.robot.active_joints)

    def _apply_spec(self, spec: SceneSpec):
        for obj, pose in zip(self.objects, spec.poses):
            _set_pose(obj, pose[:3], pose[3:])
        self.target_index = spec.target_index
        self.goal_xy, self.goal_yaw = spec.goal_xy, spec.goal_yaw
        self._place_goal_pad()

    def _place_goal_pad(self):
        q = yaw_quat(self.goal_yaw)
        self.goal_pad.set_pose(Pose.create_from_pq(p=[*self.goal_xy, 0.0004], q=q))

    def _drop_pile(self, rng: np.random.RandomState) -> bool:
        """Drop every object in random order until all rest in the workspace; False if one keeps escaping."""
        for i, obj in enumerate(self.objects):
            _set_pose(obj, _parking_pose(i).p, _parking_pose(i).q)
        dropped: list[int] = []
        for i in rng.permutation(len(self.objects)):
            dropped.append(int(i))
            self._drop_one(int(i), dropped, rng)
            for _ in range(self.config.max_redrops + 1):
                escaped = [j for j in dropped if not layout.in_workspace(self._position(j)[:2])]
                if not escaped:
                    break
                for j in escaped:
                    self._drop_one(j, dropped, rng)
            else:
                return False
        return True

    def _drop_one(self, i: int, dropped: list[int], rng: np.random.RandomState):
        """Release object ``i`` in free fall above the pile and step physics until everything rests."""
        others = [j for j in dropped if j != i]
        top = max([self._position(j)[2] + self._radius[j] for j in others], default=0.0)
        half = self.config.pile_half_size
        xy = np.asarray(layout.PILE_CENTER_XY) + rng.uniform(-half, half, size=2)
        z = top + self._radius[i] + self.config.drop_clearance
        q = rng.normal(size=4)  # a normalised 4D Gaussian is uniform on SO(3)
        _set_pose(self.objects[i], np.array([*xy, z]), q / np.linalg.norm(q))
        self._settle([self.objects[j] for j in dropped])

    def _settle(self, moving: list[Actor], check_every: int = 5):
        for step in range(1, self.config.settle_max_steps + 1):
            self.scene.step()
            if step % check_every == 0 and all(_at_rest(o) for o in moving):
                return

    def _position(self, i: int) -> np.ndarray:
        return self.objects[i].pose.p[0].numpy().astype(np.float64)

    def advance(self, action) -> None:
        """One control step with ``action`` and no observation, info or reward (the skills' fast path:
        rendering every control step would cost ~0.2 s each). Suction's slip check still runs."""
        self._step_action(action)
        self._elapsed_steps += 1

    # ---------------------------------------------------------------- measurements
    @property
    def robot_seg_ids(self) -> list[int]:
        """Per-scene segmentation ids of the robot's links (to remove the robot from the camera's cloud)."""
        return [int(link.per_scene_id[0]) for link in self.agent.robot.links]

    @property
    def target(self) -> Actor:
        """The target object."""
        return self.objects[self.target_index]

    def _measure(self, indices: list[int]) -> list[VisibilityReading]:
        """Visibility of objects ``indices`` in the top view (a few segmentation pictures for all of them)."""
        self.scene.update_render(update_sensors=False, update_human_render_cameras=False)
        return self._visibility_camera.measure([self.objects[i]._objs[0] for i in indices], [self._world_corners(i) for i in indices], self._hideable())

    def object_visibilities(self, segmentation: np.ndarray, known_alone: list[int | None]) -> list[VisibilityReading]:
        """Every object's visibility now, in object order: visible counts from ``segmentation``, the top
        camera's (H, W) per-scene ids of the current state; ``known_alone``: each object's alone count
        where still valid (its pose unchanged since), else None (pictures only for those)."""
        self.scene.update_render(update_sensors=False, update_human_render_cameras=False)
        entities, corners = [o._objs[0] for o in self.objects], [self._world_corners(i) for i in range(len(self.objects))]
        return self._visibility_camera.measure_from(segmentation, entities, corners, self._hideable(), known_alone)

    def _hideable(self) -> list:
        hideable = [o._objs[0] for o in self.objects]
        if self.agent is not None:
            hideable += [link._objs[0].entity for link in self.agent.robot.links]
        return hideable

    def _world_corners(self, i: int) -> np.ndarray:
        lo, hi = self._bbox[i]
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        pose = self.objects[i].pose
        rot = sim_quat_to_rotation(pose.q[0].numpy())
        return corners @ rot.T + pose.p[0].numpy()

    def target_visibility(self) -> VisibilityReading:
        """The target's visibility now; measured once per scene state (``evaluate`` and the perception
        both ask for it after each motion)."""
        key = self._render_state_key()
        if self._visibility_cache is None or self._visibility_cache[0] != key:
            self._visibility_cache = key, self._measure([self.target_index])[0]
        return self._visibility_cache[1]

    def _render_state_key(self) -> bytes:
        """Bytes that change whenever the picture could: the target, every object pose, the robot's joints."""
        parts = [np.array([self.target_index], np.float32)] + [o.pose.raw_pose[0].numpy() for o in self.objects]
        if self.agent is not None:
            parts += [self.agent.robot.get_qpos()[0].numpy(), self.agent.robot.pose.raw_pose[0].numpy()]
        return np.concatenate(parts).tobytes()

    def goal_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,) position, metres, and (4,) wxyz quaternion of the target resting upright at the goal."""
        lo, _ = self._bbox[self.target_index]
        return np.array([*self.goal_xy, -lo[2]]), yaw_quat(self.goal_yaw)

    def goal_error(self) -> tuple[float, float]:
        """Target's distance (metres) and angle (degrees, modulo yaw symmetry) from the goal pose."""
        goal_p, goal_q = self.goal_pose()
        pose = self.target.pose
        distance = float(np.linalg.norm(pose.p[0].numpy() - goal_p))
        rot, goal_rot = sim_quat_to_rotation(pose.q[0].numpy()), sim_quat_to_rotation(goal_q)
        order = yaw_symmetry(self.model_ids[self.target_index], self._asset_set)
        angles = []
        for k in range(order):
            c, s = np.cos(2 * np.pi * k / order), np.sin(2 * np.pi * k / order)
            sym = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            rel = (goal_rot @ sym).T @ rot
            angles.append(np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1.0, 1.0))))
        return distance, float(min(angles))

    def target_held(self) -> bool:
        """Whether the suction cup holds the target."""
        return self.agent is not None and self.agent.attached() is self.target

    def physics_fault(self) -> str:
        """'' when the simulation is sane, else what broke: a non-finite pose or velocity, an object faster
        than ``MAX_SANE_SPEED_M_S``, or one below the table top over the table (it went through)."""
        for i, obj in enumerate(self.objects):
            pose, velocity = obj.pose.raw_pose[0].numpy(), obj.linear_velocity[0].numpy()
            if not (np.isfinite(pose).all() and np.isfinite(velocity).all()):
                return f"physics_fault: object {i} ({self.model_ids[i]}) has a non-finite pose or velocity"
            if np.linalg.norm(velocity) > MAX_SANE_SPEED_M_S:
                return f"physics_fault: object {i} ({self.model_ids[i]}) moves at {np.linalg.norm(velocity):.1f} m/s"
            over_table = layout.on_table(np.array([pose[0], pose[1], 0.0]))
            if over_table and pose[2] < -THROUGH_TABLE_M:
                return f"physics_fault: object {i} ({self.model_ids[i]}) is {-pose[2]:.3f} m below the table top"
        return ""

    def evaluate(self) -> dict:
        distance, angle = self.goal_error()
        reading = self.target_visibility()
        resting = _at_rest(self.target, linear=0.05, angular=0.5)
        on_table = bool(layout.on_table(self.target.pose.p[0].numpy()))
        held = self.target_held()
        success = (
            resting and not held and distance <= self.config.success_distance and angle <= self.config.success_angle_deg
        )
        as_tensor = lambda v, dtype=torch.float32: torch.tensor([v], dtype=dtype)  # noqa: E731
        return {
            "success": as_tensor(success, torch.bool),
            "fail": as_tensor(not on_table, torch.bool),
            "target_visibility": as_tensor(reading.visibility),
            "target_visible_pixels": as_tensor(reading.visible_pixels, torch.int64),
            "target_alone_pixels": as_tensor(reading.alone_pixels, torch.int64),
            "target_held": as_tensor(held, torch.bool),
            "goal_distance": as_tensor(distance),
            "goal_angle_deg": as_tensor(angle),
        }

    def _get_obs_extra(self, info: dict):
        goal_p, goal_q = self.goal_pose()
        return {
            "target_index": torch.tensor([self.target_index]),
            "target_seg_id": torch.tensor([self.target._objs[0].per_scene_id]),
            "goal_pose": torch.tensor(np.concatenate([goal_p, goal_q]), dtype=torch.float32)[None],
        }

    # ---------------------------------------------------------------- scene files
    def current_scene(self) -> SceneSpec:
        """The current pile as a :class:`SceneSpec` (save it with ``aer_tasks.scene_file.save_scene``)."""
        poses = np.stack([np.concatenate([o.pose.p[0].numpy(), o.pose.q[0].numpy()]) for o in self.objects])
        return SceneSpec(
            model_ids=tuple(self.model_ids),
            poses=poses.astype(np.float64),
            target_index=int(self.target_index),
            goal_xy=tuple(float(v) for v in self.goal_xy),
            goal_yaw=float(self.goal_yaw),
            asset_set=self._asset_set,
            seed=None if self._episode_seed is None else int(np.asarray(self._episode_seed).reshape(-1)[0]),
            target_visibility=self.target_visibility().visibility,
        )


def _parking_pose(i: int) -> sapien.Pose:
    """Where object ``i`` waits before its drop: on the floor, far from everything."""
    return sapien.Pose(p=[3.0 + 0.5 * i, 3.0, layout.FLOOR_Z + 0.2], q=[1.0, 0.0, 0.0, 0.0])


def _set_pose(actor: Actor, p, q):
    actor.set_pose(Pose.create_from_pq(p=torch.as_tensor(np.asarray(p), dtype=torch.float32), q=torch.as_tensor(np.asarray(q), dtype=torch.float32)))
    actor.set_linear_velocity(torch.zeros(3))
    actor.set_angular_velocity(torch.zeros(3))


def _at_rest(actor: Actor, linear: float = 1e-2, angular: float = 0.1) -> bool:
    return bool(
        torch.linalg.norm(actor.linear_velocity[0]) < linear and torch.linalg.norm(actor.angular_velocity[0]) < angular
    )
