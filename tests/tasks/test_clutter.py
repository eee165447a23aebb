"""The clutter task on the real simulator and renderer: registration, piles, seeds, scene files,
visibility and the goal."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from mani_skill.utils.structs import Pose

from aer_tasks import layout
from aer_tasks.envs import TASK_ID, ClutterEnv
from aer_tasks.objects import bbox_min_max, yaw_symmetry
from aer_tasks.poses import yaw_quat
from aer_tasks.scene_file import SceneFileError, load_scene, save_scene

pytestmark = pytest.mark.render
FLAT = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]  # 90 deg about y: a box lies on its largest face


@pytest.fixture(scope="module")
def env():
    env = gym.make(TASK_ID, num_objects=12)
    yield env
    env.close()


def scene(objects, target_index=0, goal_yaw=0.0):
    return {
        "format": "ae-reorient-scene",
        "version": 1,
        "asset_set": "ycb",
        "seed": None,
        "objects": [{"model_id": m, "pose": list(p)} for m, p in objects],
        "target_index": target_index,
        "goal": {"xy": list(layout.GOAL_PAD_XY), "yaw": goal_yaw},
    }


def test_registered_id_resolves_to_this_class():
    from mani_skill.utils.registration import REGISTERED_ENVS

    assert REGISTERED_ENVS[TASK_ID].cls is ClutterEnv


@pytest.mark.slow
def test_reset_leaves_all_objects_at_rest_in_the_workspace_for_20_seeds(env):
    for seed in range(20):
        _, info = env.reset(seed=seed)
        task = env.unwrapped
        positions = np.stack([o.pose.p[0].numpy() for o in task.objects])
        speeds = np.array([float(np.linalg.norm(o.linear_velocity[0])) for o in task.objects])
        assert len(task.objects) == 12
        assert layout.in_workspace(positions[:, :2]).all(), f"seed {seed}: {positions[:, :2].round(3)}"
        assert (positions[:, 2] > 0).all() and speeds.max() < 0.02, f"seed {seed}: speeds {speeds.round(3)}"
        assert task.model_ids[task.target_index] != "036_wood_block"
        assert 0.0 <= float(info["target_visibility"]) <= 1.0


POSES_SCRIPT = """
import json, sys, gymnasium as gym, aer_tasks.envs
env = gym.make(aer_tasks.envs.TASK_ID)
env.reset(seed=int(sys.argv[1]))
t = env.unwrapped
print(json.dumps({"models": t.model_ids, "target": t.target_index,
                  "poses": [o.pose.raw_pose[0].tolist() for o in t.objects]}))
"""


@pytest.mark.slow
def test_same_seed_in_fresh_processes_gives_identical_poses():
    runs = [subprocess.Popen([sys.executable, "-c", POSES_SCRIPT, "7"], stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [json.loads(p.communicate(timeout=240)[0].strip().splitlines()[-1]) for p in runs]
    assert outputs[0]["models"] == outputs[1]["models"] and outputs[0]["target"] == outputs[1]["target"]
    np.testing.assert_array_equal(np.array(outputs[0]["poses"]), np.array(outputs[1]["poses"]))


@pytest.mark.slow
def test_saved_scene_replays_within_1mm(env, tmp_path):
    env.reset(seed=3)
    spec = env.unwrapped.current_scene()
    path = save_scene(spec, tmp_path / "scene.json")
    env.reset(options={"scene": str(path)})
    replayed = env.unwrapped.current_scene()
    assert replayed.model_ids == spec.model_ids and replayed.target_index == spec.target_index
    assert np.abs(replayed.poses[:, :3] - spec.poses[:, :3]).max() < 1e-3
    assert abs(replayed.target_visibility - spec.target_visibility) < 0.01


@pytest.mark.slow
def test_get_state_set_state_round_trips(env):
    env.reset(seed=4)
    task = env.unwrapped
    state = task.get_state()
    before = task.target.pose.raw_pose.clone()
    task.target.set_pose(Pose.create_from_pq(p=[0.3, 0.2, 0.4]))
    task.scene.step()
    assert not np.allclose(task.target.pose.raw_pose.numpy(), before.numpy())
    task.set_state(state)
    np.testing.assert_allclose(task.target.pose.raw_pose.numpy(), before.numpy(), atol=1e-6)


@pytest.mark.slow
def test_observe_pose_leaves_no_robot_pixel_in_the_top_camera(env):
    obs, _ = env.reset(seed=5)
    task = env.unwrapped
    robot_ids = [link.per_scene_id[0].item() for link in task.agent.robot.links]
    seg = obs["sensor_data"]["top_camera"]["segmentation"][0, ..., 0].numpy()
    assert seg.shape == (480, 640)
    assert int(np.isin(seg, robot_ids).sum()) == 0
    task.agent.robot.set_qpos(task.agent.keyframes["rest"].qpos)
    seg = task.get_obs()["sensor_data"]["top_camera"]["segmentation"][0, ..., 0].numpy()
    assert int(np.isin(seg, robot_ids).sum()) > 10_000, "the check must see the arm when it is over the table"


def test_lone_target_is_fully_visible(env):
    _, info = env.reset(options={"scene": scene([("004_sugar_box", [0.5, 0.0, 0.0226, *FLAT])])})
    assert float(info["target_visibility"]) == pytest.approx(1.0, abs=0.01)
    assert int(info["target_alone_pixels"]) > 1000


def test_target_under_a_larger_box_is_invisible(env):
    target = ("004_sugar_box", [0.5, 0.0, 0.0226, *FLAT])
    cover = ("003_cracker_box", [0.5, 0.0, 0.0452 + 0.0359 + 0.005, *FLAT])
    _, info = env.reset(options={"scene": scene([target, cover])})
    assert float(info["target_visibility"]) == pytest.approx(0.0, abs=0.01)


def test_half_covered_target_is_half_visible(env):
    # the cover's edge runs under the camera's centre (no parallax) across the target's middle
    target = ("004_sugar_box", [0.5, 0.0, 0.0226, *FLAT])
    cover = ("003_cracker_box", [0.5 + 0.1067, 0.0, 0.0452 + 0.0359 + 0.005, *FLAT])
    _, info = env.reset(options={"scene": scene([target, cover])})
    assert float(info["target_visibility"]) == pytest.approx(0.5, abs=0.1)


@pytest.mark.slow
def test_batched_measurement_of_a_pile_matches_measuring_each_object_alone(env):
    env.reset(seed=7)
    task = env.unwrapped
    every = list(range(len(task.objects)))
    together = task._measure(every)
    one_by_one = [task._measure([i])[0] for i in every]
    assert sum(r.visible_pixels > 0 for r in together) >= 4, "the check needs several visible objects"
    for a, b in zip(together, one_by_one):
        # other viewports round a few edge pixels differently; nothing else may differ
        assert abs(a.visible_pixels - b.visible_pixels) <= 5
        assert a.visibility == pytest.approx(b.visibility, abs=0.002)


def test_target_visibility_is_measured_again_when_the_scene_changes(env):
    target = ("004_sugar_box", [0.5, 0.0, 0.0226, *FLAT])
    cover = ("003_cracker_box", [0.5, 0.4, 0.0452 + 0.0359 + 0.005, *FLAT])
    env.reset(options={"scene": scene([target, cover])})
    task = env.unwrapped
    assert task.target_visibility().visibility == pytest.approx(1.0, abs=0.01)
    task.objects[1].set_pose(Pose.create_from_pq(p=[0.5, 0.0, 0.0452 + 0.0359 + 0.005], q=FLAT))
    assert task.target_visibility().visibility == pytest.approx(0.0, abs=0.01)


def test_success_at_the_goal_pose_modulo_box_symmetry(env):
    env.reset(options={"scene": scene([("003_cracker_box", [0.5, 0.0, 0.0359, *FLAT])], goal_yaw=0.3)})
    task = env.unwrapped
    goal_p, _ = task.goal_pose()
    for yaw, expected in ((0.3, True), (0.3 + np.pi, True), (0.3 + np.radians(30), False)):
        task.target.set_pose(Pose.create_from_pq(p=goal_p, q=yaw_quat(yaw)))
        info = task.evaluate()
        assert bool(info["success"]) is expected, (yaw, float(info["goal_angle_deg"]))
    task.target.set_pose(Pose.create_from_pq(p=goal_p + [0.03, 0, 0], q=yaw_quat(0.3)))
    assert not bool(task.evaluate()["success"])
    task.target.set_pose(Pose.create_from_pq(p=[0.5, 0.0, -0.5]))
    assert bool(task.evaluate()["fail"])


@pytest.mark.parametrize("model_id", ["006_mustard_bottle", "019_pitcher_base"])
def test_a_half_turned_target_succeeds_exactly_when_its_mesh_has_that_symmetry(env, model_id):
    """The shared set's mustard bottle has no spout and one colour: turned 180 deg about the vertical at the
    goal it is the same pose (its mesh within 1.6 mm of itself), as a box's is; the pitcher's handle is not."""
    lo, _ = bbox_min_max(model_id, "ycb")
    env.reset(options={"scene": scene([(model_id, [0.5, 0.0, -lo[2], 1.0, 0.0, 0.0, 0.0])], goal_yaw=0.3)})
    task = env.unwrapped
    goal_p, _ = task.goal_pose()
    task.target.set_pose(Pose.create_from_pq(p=goal_p, q=yaw_quat(0.3 + np.pi)))
    info = task.evaluate()
    assert bool(info["success"]) is (yaw_symmetry(model_id, "ycb") == 2), float(info["goal_angle_deg"])


def test_bad_scene_files_are_rejected_with_the_field_named(tmp_path):
    good = scene([("004_sugar_box", [0.5, 0.0, 0.0226, *FLAT])])
    missing = {k: v for k, v in good.items() if k != "target_index"}
    with pytest.raises(SceneFileError, match="missing field 'target_index'"):
        load_scene(missing)
    unknown = json.loads(json.dumps(good))
    unknown["objects"][0]["model_id"] = "077_rubiks_cube"
    with pytest.raises(SceneFileError, match="unknown model id '077_rubiks_cube'"):
        load_scene(unknown)
    outside = json.loads(json.dumps(good))
    outside["objects"][0]["pose"][0] = 2.0
    with pytest.raises(SceneFileError, match="outside the workspace"):
        load_scene(outside)
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(SceneFileError, match="not readable JSON"):
        load_scene(tmp_path / "broken.json")


def test_bad_task_config_names_the_key():
    from aer_tasks.config_checks import ConfigError

    with pytest.raises(ConfigError, match="key 'num_objects'"):
        gym.make(TASK_ID, num_objects=0)
    with pytest.raises(ConfigError, match="unknown model id 'banana'"):
        gym.make(TASK_ID, model_ids=("banana",))
    with pytest.raises(ConfigError, match=r"key 'pile_half_size'.*0\.81 m from the robot base.*use at most 0\.255"):
        gym.make(TASK_ID, pile_half_size=0.3)


@pytest.mark.slow
@pytest.mark.render
def test_a_band_no_pile_meets_fails_at_the_reset_with_the_fix_not_at_gym_make():
    from aer_tasks.clutter import SceneGenerationError

    # ManiSkill's constructor resets once (seed 2022): a band no pile meets used to fail there, whatever the seed
    env = gym.make(TASK_ID, num_objects=4, asset_set="proxy", target_visibility_range=(0.011, 0.0111), max_scene_attempts=2)
    try:
        with pytest.raises(SceneGenerationError, match="no pile in 2 attempts.*widen target_visibility_range"):
            env.reset(seed=0)
    finally:
        env.close()


@pytest.mark.slow
def test_proxy_object_set_builds_primitives_of_the_catalogue_sizes():
    from aer_tasks.objects import CATALOGUE

    env = gym.make(TASK_ID, asset_set="proxy", num_objects=4)
    try:
        _, info = env.reset(seed=1)
        task = env.unwrapped
        positions = np.stack([o.pose.p[0].numpy() for o in task.objects])
        assert layout.in_workspace(positions[:, :2]).all()
        for obj, model_id in zip(task.objects, task.model_ids):
            mass = obj._bodies[0].mass
            assert mass == pytest.approx(CATALOGUE[model_id].mass, rel=0.02), model_id
        assert 0.0 <= float(info["target_visibility"]) <= 1.0
    finally:
        env.close()


@pytest.mark.slow
def test_physics_faults_are_detected_and_named(env):
    import torch

    env.reset(seed=0)
    task = env.unwrapped
    assert task.physics_fault() == ""
    task.objects[1].set_linear_velocity(torch.tensor([0.0, 0.0, 9.0]))
    assert "moves at 9.0 m/s" in task.physics_fault() and "object 1" in task.physics_fault()
    task.objects[1].set_linear_velocity(torch.zeros(3))
    p = task.objects[2].pose.p[0].clone()
    task.objects[2].set_pose(Pose.create_from_pq(p=torch.tensor([p[0], p[1], -0.1])))
    assert "below the table top" in task.physics_fault() and "object 2" in task.physics_fault()
