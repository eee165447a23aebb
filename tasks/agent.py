"""The suction Panda as a ManiSkill agent (uid ``panda_suction``).

This module owns:

- the robot description: the URDF template and SRDF in ``assets/panda_suction/``, resolved into a cache
  folder whose mesh paths point into the installed mani_skill package (:func:`resolved_urdf_path`);
- :class:`PandaSuction`: the Panda arm (joints 1-7, links 0-8 of ManiSkill's panda_v2.urdf) with a
  suction cup instead of the hand, its controllers and keyframes (``rest``, ``observe``);
- the suction tool on that agent, as Ravens' suction gripper has it: :meth:`PandaSuction.activate`,
  :meth:`PandaSuction.release`, :meth:`PandaSuction.attached`, :meth:`PandaSuction.is_contacting`,
  :meth:`PandaSuction.held_touches`, :meth:`PandaSuction.held_contacts`, with the realism switches of :class:`SuctionConfig` (and
  :class:`Drop`, what the slip check saw when it let an object go).

Frames: the TCP link ``suction_tip`` sits at the cup's free end; its +z axis is the cup axis and points
out of the cup. Suction works on the CPU sim with a single env only.
"""

from __future__ import annotations

import hashlib
import os
import re
import string
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sapien
import sapien.physx as physx
from mani_skill import PACKAGE_ASSET_DIR
from mani_skill.agents.base_agent import BaseAgent, Keyframe
from mani_skill.agents.controllers import (
    PDEEPoseControllerConfig,
    PDJointPosControllerConfig,
    deepcopy_dict,
)
from mani_skill.agents.registration import register_agent
from mani_skill.utils import sapien_utils
from mani_skill.utils.structs.actor import Actor

from aer_tasks.config_checks import check

ASSET_DIR = Path(__file__).resolve().parent / "assets" / "panda_suction"
"""Folder of the URDF template (``panda_suction.urdf.in``) and the SRDF (``panda_suction.srdf``)."""

ROBOT_NAME = "panda_suction"
CUP_RADIUS_M = 0.02
"""Radius of the suction cup cylinder (as in the URDF template), metres."""


def cache_dir() -> Path:
    """Root folder of resolved robot files: ``$XDG_CACHE_HOME/ae-reorient/panda_suction`` (default ~/.cache)."""
    root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return root / "ae-reorient" / ROBOT_NAME


def _write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename, so readers never see a partial file."""
    if path.exists() and path.read_text() == text:
        return
    with tempfile.NamedTemporaryFile("w", dir=path.parent, prefix=path.name, suffix=".tmp", delete=False) as f:
        f.write(text)
    os.replace(f.name, path)


def resolved_urdf_path() -> Path:
    """Path of the resolved URDF, with its SRDF beside it under the same stem (as mplib and SAPIEN expect).

    The template's ``${franka_description}`` becomes the path of the franka_description folder of the
    installed mani_skill package, *relative* to the resolved URDF's folder: mplib 0.1.1 prefixes every mesh
    filename with the URDF's folder, so absolute paths break it. Files live in ``cache_dir()/<hash>/``, the
    hash covering the template, the SRDF and the absolute mesh folder, so a changed template or another
    mani_skill install gets its own folder. Idempotent and safe for concurrent processes.
    """
    franka = Path(PACKAGE_ASSET_DIR).resolve() / "robots" / "panda" / "franka_description"
    template = (ASSET_DIR / f"{ROBOT_NAME}.urdf.in").read_text()
    srdf = (ASSET_DIR / f"{ROBOT_NAME}.srdf").read_text()
    digest = hashlib.sha256("\0".join([template, srdf, franka.as_posix()]).encode()).hexdigest()[:16]
    folder = cache_dir().resolve() / digest
    folder.mkdir(parents=True, exist_ok=True)
    rel_franka = Path(os.path.relpath(franka, folder)).as_posix()
    urdf = string.Template(template).substitute(franka_description=rel_franka)
    _write_atomic(folder / f"{ROBOT_NAME}.srdf", srdf)  # first: whoever sees the URDF finds its SRDF
    _write_atomic(folder / f"{ROBOT_NAME}.urdf", urdf)
    return folder / f"{ROBOT_NAME}.urdf"


def resolved_srdf_path() -> Path:
    """Path of the SRDF that belongs to :func:`resolved_urdf_path`."""
    return resolved_urdf_path().with_suffix(".srdf")


_WELD_LINEAR = (1e7, 1e4)
"""Ideal weld's linear drive: stiffness (N/m) and damping (N s/m), no force limit."""
_WELD_ANGULAR = (1e6, 1e3)
"""Ideal weld's angular (slerp) drive: stiffness (N m/rad) and damping (N m s/rad), no torque limit."""


@dataclass(frozen=True)
class SuctionConfig:
    """How the suction cup seals and holds. Defaults are the realistic model; ``ideal=True`` is ReorientBot's."""

    ideal: bool = False
    """Hold with a near-rigid weld (a very stiff six-axis drive without force limits: the object turns
    under 0.1 deg in the cup, never slips), as in ReorientBot's experiments. When True, the hold_* fields and ``max_slip_m`` are unused."""
    max_contact_distance_m: float = 0.002
    """A contact point counts as touching when its separation is at most this (m; negative = penetration)."""
    max_seal_angle_deg: float | None = 20.0
    """Attach only if every touching contact normal is within this angle of the cup axis (deg); None: any angle."""
    hold_stiffness: float = 1.0e4
    """Linear stiffness of the hold drive along each axis (N/m)."""
    hold_damping: float = 1.0e2
    """Linear damping of the hold drive (N s/m)."""
    hold_force_limit_n: float = 50.0
    """Largest force the hold drive applies along each axis (N); ~ a 20 mm cup at -40 kPa."""
    hold_rot_stiffness: float = 50.0
    """Angular (slerp) stiffness of the hold drive (N m/rad)."""
    hold_rot_damping: float = 5.0
    """Angular damping of the hold drive (N m s/rad)."""
    hold_torque_limit_nm: float = 2.0
    """Largest torque the hold drive applies (N m)."""
    max_slip_m: float | None = 0.01
    """Release when the held object's origin is farther than this from where the hold drive pulls it (m),
    checked before every sim step (see :meth:`PandaSuction.before_simulation_step`); None: never drop."""

    def __post_init__(self):
        check(self.max_contact_distance_m >= 0, "max_contact_distance_m", "must be >= 0")
        angle = self.max_seal_angle_deg
        check(angle is None or 0 < angle <= 90, "max_seal_angle_deg", f"must be in (0, 90] or None, got {angle}")
        for key in ("hold_stiffness", "hold_damping", "hold_force_limit_n", "hold_rot_stiffness",
                    "hold_rot_damping", "hold_torque_limit_nm"):
            check(getattr(self, key) >= 0, key, f"must be >= 0, got {getattr(self, key)}")
        check(self.max_slip_m is None or self.max_slip_m > 0, "max_slip_m", "must be > 0 or None")


@dataclass(frozen=True)
class _Touch:
    """The cup touching one actor: the actor, its smallest separation (m), the (N, 3) touching-point normals."""

    actor: Actor
    separation_m: float
    normals: np.ndarray


@dataclass(frozen=True)
class Drop:
    """The slip check's last drop: how far the object had slipped (m) and what else it touched then
    (entity names, the cup excluded; empty: it slid out in free air, the hold's force or torque limit)."""

    slip_m: float
    touching: tuple[str, ...]

    def text(self) -> str:
        where = f"while touching {', '.join(self.touching)}" if self.touching else "touching nothing else"
        return f"slipped {100 * self.slip_m:.1f} cm in the cup {where}"


ARM_JOINT_NAMES = [f"panda_joint{i}" for i in range(1, 8)]


@register_agent()
class PandaSuction(BaseAgent):
    """Franka Panda with a suction cup, modelled on ManiSkill's ``PandaStick``.

    Control modes: ``pd_joint_pos`` (default; absolute joint targets in rad, for planned trajectories),
    ``pd_joint_delta_pos`` (normalised deltas, at most 0.1 rad per step), ``pd_ee_delta_pose``
    (normalised TCP deltas, at most 0.1 m and 0.1 rad per step).

    Suction: call :meth:`activate` with the cup touching an object, :meth:`release` to drop it. While an
    object is held, :meth:`before_simulation_step` (called by ``BaseEnv.step`` before every physics step)
    drops it when it slips; code that steps ``scene.step()`` directly must call :meth:`check_slip` itself.
    """

    uid = ROBOT_NAME
    urdf_path = str(resolved_urdf_path())
    keyframes = dict(
        rest=Keyframe(qpos=np.array([0.0, np.pi / 8, 0.0, -np.pi * 5 / 8, 0.0, np.pi * 3 / 4, np.pi / 4]), pose=sapien.Pose()),
        observe=Keyframe(qpos=np.array([0.0, -1.7, 0.0, -2.9, 0.0, 1.4, np.pi / 4]), pose=sapien.Pose()),
    )
    """``rest``: arm bent over the table, cup down. ``observe``: folded up and back over the base, so that a
    top-down camera 1 m above the workspace centre (0.5, 0) sees none of the moving links (fovy 50 deg; none
    of the cup or link7 up to fovy 60 deg). The fixed base link0 reaches x = 0.072 m and stays visible there."""

    arm_joint_names = ARM_JOINT_NAMES
    tcp_link_name = "suction_tip"
    cup_link_name = "suction_cup"

    arm_stiffness = 1e3
    arm_damping = 1e2
    arm_force_limit = 100

    @property
    def _controller_configs(self):
        gains = dict(stiffness=self.arm_stiffness, damping=self.arm_damping, force_limit=self.arm_force_limit)
        pd_joint_pos = PDJointPosControllerConfig(
            self.arm_joint_names, lower=None, upper=None, normalize_action=False, **gains
        )
        pd_joint_delta_pos = PDJointPosControllerConfig(
            self.arm_joint_names, lower=-0.1, upper=0.1, use_delta=True, **gains
        )
        pd_ee_delta_pose = PDEEPoseControllerConfig(
            joint_names=self.arm_joint_names,
            pos_lower=-0.1,
            pos_upper=0.1,
            rot_lower=-0.1,
            rot_upper=0.1,
            ee_link=self.tcp_link_name,
            urdf_path=self.urdf_path,
            **gains,
        )
        return deepcopy_dict(
            dict(
                pd_joint_pos=dict(arm=pd_joint_pos),
                pd_joint_delta_pos=dict(arm=pd_joint_delta_pos),
                pd_ee_delta_pose=dict(arm=pd_ee_delta_pose),
            )
        )

    def _after_init(self):
        self.tcp = sapien_utils.get_obj_by_name(self.robot.get_links(), self.tcp_link_name)
        self.cup = sapien_utils.get_obj_by_name(self.robot.get_links(), self.cup_link_name)
        self.suction_config = SuctionConfig()
        self._held: Actor | None = None
        self._drive: physx.PhysxDriveComponent | None = None
        self.last_drop: Drop | None = None
        """The slip check's last drop since the last :meth:`activate` that attached (None: none)."""

    # ------------------------------------------------------------------ #
    # Suction: public API
    # ------------------------------------------------------------------ #
    def configure_suction(self, config: SuctionConfig) -> None:
        """Use ``config`` for the next :meth:`activate`; refused while an object is held."""
        if self._held is not None:
            raise RuntimeError("configure_suction while holding an object: release() first")
        self.suction_config = config

    def activate(self, candidates: list[Actor] | None = None) -> Actor | None:
        """Attach the object the cup touches and return it; None if nothing touching seals.

        Args:
            candidates: actors that may be picked; None means every dynamic actor of the scene.

        Touching uses the contacts of the last physics step (``scene.px.get_contacts()``). Among touching
        candidates, the one closest to the cup is taken if its contact normals pass the seal angle check.
        If an object is already held, it is returned unchanged.
        """
        self._require_single_env()
        if self._held is not None:
            return self._held
        touching = self._touching(candidates)
        if not touching:
            return None
        closest = min(touching.values(), key=lambda t: t.separation_m)
        if not self._seals(closest.normals):
            return None
        self._attach(closest.actor)
        return closest.actor

    def release(self) -> Actor | None:
        """Remove the hold on the attached object and return it (None if nothing was held)."""
        held = self._held
        if self._drive is not None:
            self._drive.entity.remove_component(self._drive)
        self._held, self._drive = None, None
        return held

    def attached(self) -> Actor | None:
        """The object held now, or None."""
        return self._held

    def is_contacting(self, actor: Actor) -> bool:
        """Whether the cup touches ``actor`` (a contact point within ``max_contact_distance_m``)."""
        self._require_single_env()
        return actor._objs[0] in self._touching([actor])

    def slip_m(self) -> float:
        """Distance (m) of the held object's origin from where the hold pulls it; 0.0 when nothing is held."""
        if self._drive is None:
            return 0.0
        target = self._cup_body().entity_pose * self._drive.pose_in_parent
        return float(np.linalg.norm(self._held_body().entity_pose.p - target.p))

    def check_slip(self) -> Actor | None:
        """Release and return the held object if it slipped more than ``max_slip_m``; else return None."""
        cfg = self.suction_config
        if self._drive is None or cfg.ideal or cfg.max_slip_m is None:
            return None
        slip = self.slip_m()
        if slip > cfg.max_slip_m:
            self.last_drop = Drop(slip, self.held_contacts())
            return self.release()
        return None

    # ------------------------------------------------------------------ #
    # ManiSkill hooks
    # ------------------------------------------------------------------ #
    def before_simulation_step(self):
        """Run the controller, then the slip check; ``BaseEnv.step`` calls this before every physics step."""
        super().before_simulation_step()
        self.check_slip()

    def reset(self, init_qpos=None):
        """Drop any held object, then reset the arm as ``BaseAgent.reset`` does (called on every env reset)."""
        self.release()
        super().reset(init_qpos)

    # ------------------------------------------------------------------ #
    # Suction: internals
    # ------------------------------------------------------------------ #
    def _require_single_env(self) -> None:
        if self.scene.num_envs != 1 or self.scene.gpu_sim_enabled:
            raise NotImplementedError(
                f"PandaSuction suction needs the CPU sim with one env (num_envs={self.scene.num_envs}, "
                f"gpu_sim={self.scene.gpu_sim_enabled})"
            )

    def _cup_body(self) -> physx.PhysxArticulationLinkComponent:
        return self.cup._objs[0]

    def _held_body(self) -> physx.PhysxRigidDynamicComponent:
        return self._held._bodies[0]

    def _pickable(self, candidates: list[Actor] | None) -> dict[sapien.Entity, Actor]:
        """Map each pickable actor's entity to the actor: the candidates, or every dynamic actor."""
        actors = candidates if candidates is not None else list(self.scene.actors.values())
        return {a._objs[0]: a for a in actors if a.px_body_type == "dynamic"}

    def _contact_points(self, entity: sapien.Entity) -> dict[sapien.Entity, list]:
        """The contact points, within ``max_contact_distance_m``, between ``entity`` and each entity it
        touches now, keyed by the other entity."""
        limit = self.suction_config.max_contact_distance_m
        points: dict[sapien.Entity, list] = {}
        for contact in self.scene.px.get_contacts():
            entities = [b.entity for b in contact.bodies]
            if entity not in entities:
                continue
            close = [p for p in contact.points if p.separation <= limit]
            if close:
                points.setdefault(entities[1 - entities.index(entity)], []).extend(close)
        return points

    def _touching(self, candidates: list[Actor] | None) -> dict[sapien.Entity, _Touch]:
        """Touching pickable actors, keyed by entity (Actor equality compares tensors)."""
        pickable = self._pickable(candidates)
        return {
            other: _Touch(pickable[other], min(p.separation for p in points), np.array([p.normal for p in points], dtype=np.float64))
            for other, points in self._contact_points(self._cup_body().entity).items() if other in pickable
        }

    def held_touches(self, actor: Actor) -> bool:
        """Whether the held object touches ``actor`` (a contact point within ``max_contact_distance_m``);
        False when nothing is held."""
        return self._held is not None and actor._objs[0] in self._contact_points(self._held_body().entity)

    def held_contacts(self) -> tuple[str, ...]:
        """Names of the actors the held object touches now (a contact point within ``max_contact_distance_m``),
        as they were built (without ManiSkill's ``scene-0_`` prefix), the cup excluded, sorted; () when
        nothing is held."""
        if self._held is None:
            return ()
        cup = self._cup_body().entity
        return tuple(sorted(re.sub(r"^scene-\d+_", "", other.name)  # ManiSkill's sub-scene prefix
                            for other in self._contact_points(self._held_body().entity) if other is not cup))

    def _seals(self, normals: np.ndarray) -> bool:
        """Whether every contact normal ((N, 3), either sign) is within the seal angle of the cup axis."""
        max_angle = self.suction_config.max_seal_angle_deg
        if max_angle is None:
            return True
        axis = self.tcp.pose.sp.to_transformation_matrix()[:3, 2]
        cos = np.abs(normals @ axis) / np.linalg.norm(normals, axis=1)
        return bool(np.all(cos >= np.cos(np.deg2rad(max_angle))))

    def _attach(self, actor: Actor) -> None:
        """Create the hold drive from the cup to ``actor`` at their current relative pose."""
        cup, obj = self._cup_body(), actor._bodies[0]
        pose_in_cup = cup.entity_pose.inv() * obj.entity_pose
        drive = self.scene.sub_scenes[0].create_drive(cup, pose_in_cup, obj, sapien.Pose())
        cfg = self.suction_config
        if cfg.ideal:
            # A very stiff drive, not zero-range limits: PhysX rejects empty angular limits (a twist pair
            # needs lower < upper, a cone positive angles) and the held object then turned 4-115 deg in the cup.
            for set_drive in (drive.set_drive_property_x, drive.set_drive_property_y, drive.set_drive_property_z):
                set_drive(*_WELD_LINEAR, np.inf)
            drive.set_drive_property_slerp(*_WELD_ANGULAR, np.inf)
        else:
            # PhysX reads drive limits as impulses per physics step (eDRIVE_LIMITS_ARE_FORCES is not set).
            dt = self.scene.timestep
            for set_drive in (drive.set_drive_property_x, drive.set_drive_property_y, drive.set_drive_property_z):
                set_drive(cfg.hold_stiffness, cfg.hold_damping, cfg.hold_force_limit_n * dt)
            drive.set_drive_property_slerp(cfg.hold_rot_stiffness, cfg.hold_rot_damping, cfg.hold_torque_limit_nm * dt)
        drive.set_drive_target(sapien.Pose())
        self._held, self._drive, self.last_drop = actor, drive, None
