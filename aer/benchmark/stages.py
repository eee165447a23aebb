"""What the benchmark times, one function per section of its report: perception, the primitives, the
push transition of the training env, the policy's decision, the learning update, parallel collection.

Each returns :class:`aer.benchmark.timing.StageTiming` rows (milliseconds; ratio rows in x).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from aer import seeds
from aer.benchmark.timing import StageTiming, rss_mib, summarize, time_stage
from aer.benchmark.vpg_baseline import VPGDenseNetFCN, torchvision_available
from aer.preflight import cpu_count

PUSH_ROBOT_TIME_GOAL_MS = 6000.0
"""Goal for a push's simulated robot time (issue 18), milliseconds."""
GRASP_ROBOT_TIME_GOAL_MS = 4000.0
"""Goal for a grasp's simulated robot time (issue 18), milliseconds."""


def primitive_stages(repeats: int) -> list[StageTiming]:
    """Plan and execution time of a push and of a grasp of a lone box, each from a fresh scene."""
    import gymnasium as gym

    from aer.skills.grasp import GraspConfig, grasp
    from aer.skills.motion import SuctionArm
    from aer.skills.push import PushConfig, push
    from aer.vision.heightmap import CameraFrame, obstacle_points
    from aer_tasks.envs import TASK_ID

    flat = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]
    scene = {
        "format": "ae-reorient-scene", "version": 1, "asset_set": "ycb", "seed": None,
        "objects": [{"model_id": "004_sugar_box", "pose": [0.45, 0.0, 0.0226, *flat]}],
        "target_index": 0, "goal": {"xy": [0.30, -0.56], "yaw": 0.0},
    }
    env = gym.make(TASK_ID, num_objects=1)
    rows: dict[str, list[float]] = {}
    for i in range(repeats + 1):  # the first run warms up
        obs, _ = env.reset(options={"scene": scene})
        task, planner = env.unwrapped, SuctionArm(env)
        frame = CameraFrame.from_observation(obs)
        start = time.perf_counter()
        pushed = push(planner, start_xy=np.array([0.45 - 0.088 - 0.05, 0.0]), direction=0, config=PushConfig(),
                      observe_qpos=task.agent.keyframes["observe"].qpos, obstacles=obstacle_points(frame, task.robot_seg_ids))
        push_wall = (time.perf_counter() - start) * 1e3
        frame = CameraFrame.capture(task)
        start = time.perf_counter()
        grasped = grasp(planner, frame=frame, target_id=int(obs["extra"]["target_seg_id"]), target_index=0,
                        config=GraspConfig(), rng=np.random.default_rng(i))
        grasp_wall = (time.perf_counter() - start) * 1e3
        if i == 0:
            continue
        for key, value in (
            ("push: wall, planning + execution", push_wall), ("push: planning (wall)", pushed.planning_time_s * 1e3),
            ("push: simulated robot time", pushed.sim_time_s * 1e3), ("grasp: wall, planning + execution", grasp_wall),
            ("grasp: planning (wall)", grasped.planning_time_s * 1e3), ("grasp: simulated robot time", grasped.sim_time_s * 1e3),
        ):
            rows.setdefault(key, []).append(value)
    env.close()
    goals = {"push: simulated robot time": PUSH_ROBOT_TIME_GOAL_MS, "grasp: simulated robot time": GRASP_ROBOT_TIME_GOAL_MS}
    return [summarize(name, samples, goals.get(name)) for name, samples in rows.items()]


def perception_stages(scene_path: Path, repeats: int) -> list[StageTiming]:
    """Time the perception stages on one shipped 12-object scene."""
    import gymnasium as gym

    from aer.episode.perception import Perceiver
    from aer.geometry import roi_window
    from aer.vision.heightmap import CameraFrame, make_heightmaps
    from aer.vision.pose_estimation import PoseEstimationConfig, target_pose
    from aer_tasks.envs import TASK_ID

    env = gym.make(TASK_ID)
    obs, _ = env.reset(options={"scene": str(scene_path)})
    task = env.unwrapped
    target_id = int(obs["extra"]["target_seg_id"])
    model_id = task.model_ids[task.target_index]
    perceiver = Perceiver()
    frame = CameraFrame.from_observation(obs)
    maps = make_heightmaps(frame)
    target_mask = maps.mask_of(target_id)
    window = roi_window(target_mask)
    stages = [
        time_stage("render + read out: top camera RGB-D + segmentation (640x480)", lambda: task.get_obs(info={}), repeats),
        time_stage("visibility of the target (window pictures, everything / target alone)", lambda: task._measure([task.target_index]), repeats),
        time_stage("visibility of every object (reset's target draw)", lambda: task._measure(list(range(len(task.objects)))), max(3, repeats // 3)),
        time_stage("depth -> heightmaps (height, colour, id)", lambda: make_heightmaps(CameraFrame.from_observation(obs)), repeats),
        time_stage("ROI window", lambda: roi_window(maps.mask_of(target_id)), repeats),
        time_stage("action mask (16 x 224 x 224)", lambda: perceiver.action_mask(maps.height, target_mask, window), repeats),
        time_stage("depth -> heightmaps + ROI", lambda: roi_window(make_heightmaps(CameraFrame.from_observation(obs)).mask_of(target_id)), repeats, goal_ms=20.0),
        time_stage("perceive: heightmaps + ROI + action mask", lambda: perceiver.perceive(CameraFrame.from_observation(obs), target_id), repeats, goal_ms=20.0),
        time_stage("target pose estimate (PCA + ICP)", lambda: target_pose(PoseEstimationConfig(), frame, target_id, model_id, "ycb"), max(3, repeats // 3)),
    ]
    env.close()
    return stages


def policy_stages(repeats: int) -> list[StageTiming]:
    """One push decision (Q maps over 16 x 224 x 224 + masked argmax, batch 1, all cores): our FCN in both
    direction modes and the VPG-style DenseNet-121 FCN, then the ratio DenseNet / ours (the last two rows
    only when torchvision is installed: :func:`aer.benchmark.vpg_baseline.torchvision_available`)."""
    import torch

    from aer.geometry import NUM_DIRECTIONS, ROI
    from aer.learning.fcn import FCNConfig, PushFCN
    from aer.learning.policies import learned_push

    generator = torch.Generator().manual_seed(0)
    height = torch.rand(1, 1, ROI, ROI, generator=generator) * 0.2
    target = (torch.rand(1, 1, ROI, ROI, generator=generator) > 0.9).float()
    mask = torch.rand(NUM_DIRECTIONS * ROI * ROI, generator=generator) > 0.5
    nets = {
        "our FCN, 16 rotated passes (default)": PushFCN(FCNConfig(directions="rotate")).eval(),
        "our FCN, 16 output channels": PushFCN(FCNConfig(directions="channels")).eval(),
    }
    if torchvision_available():
        nets["VPG-style DenseNet-121 FCN, 16 rotated passes"] = VPGDenseNetFCN()
    stages = []
    with torch.no_grad():
        for name, net in nets.items():
            runs = repeats if "DenseNet" not in name else max(3, repeats // 10)
            stages.append(time_stage(f"decision: {name}", lambda net=net: learned_push(net, height, target, mask), runs))
    if len(stages) == 3:
        ratio = stages[2].median_ms / stages[0].median_ms
        stages.append(StageTiming("ratio DenseNet / ours, default (x, goal >= 10x)", ratio, ratio, ratio, 1, 10.0, higher_is_better=True))
    return stages


def learning_stages(repeats: int, batch_size: int = 8) -> list[StageTiming]:
    """A prioritized-replay sample (and unpacking) plus one online DQN update of the default FCN (the
    trainer's loss, :class:`aer.learning.push_loss.GroupLoss` at gamma 0.5), batch ``batch_size``, on stored
    transitions of the real layout (:func:`aer.learning.replay.compact`)."""
    import tempfile

    import torch
    from tensordict import TensorDict
    from torchrl.data import LazyMemmapStorage, TensorDictPrioritizedReplayBuffer
    from torchrl.objectives import HardUpdate

    from aer.geometry import NUM_DIRECTIONS, ROI
    from aer.learning.fcn import PushFCN
    from aer.learning.push_loss import GroupLoss, online_transitions
    from aer.learning.replay import compact, expand

    n = NUM_DIRECTIONS * ROI * ROI
    net = PushFCN()
    loss = GroupLoss(net, gamma=0.5, rank_weight=0.0)
    HardUpdate(loss.dqn, value_network_update_interval=100)  # as the trainer's (not stepped: one update is timed)
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-4)
    obs = lambda: {"height": torch.rand(64, 1, ROI, ROI) * 0.2, "target_mask": (torch.rand(64, 1, ROI, ROI) > 0.9).float(),  # noqa: E731
                   "action_mask": torch.rand(64, n) > 0.5, "visibility": torch.rand(64, 1)}
    batch = TensorDict({**obs(), "action": torch.randint(n, (64,)), "next": {**obs(), "reward": torch.rand(64, 1),
                        "done": torch.zeros(64, 1, dtype=torch.bool), "terminated": torch.zeros(64, 1, dtype=torch.bool),
                        "truncated": torch.zeros(64, 1, dtype=torch.bool)}}, [64])
    batch["action_mask"][torch.arange(64), batch["action"]] = True  # the taken push was valid
    with tempfile.TemporaryDirectory() as scratch:
        buffer = TensorDictPrioritizedReplayBuffer(alpha=0.6, beta=0.4, storage=LazyMemmapStorage(64, scratch_dir=scratch), batch_size=batch_size)
        buffer.extend(compact(batch))

        def update():
            sample = buffer.sample()
            data = online_transitions(expand(sample))
            value = loss(data)["loss"]
            optimizer.zero_grad()
            value.backward()
            optimizer.step()
            sample["td_error"] = data["td_error"].reshape(-1, 1)
            buffer.update_tensordict_priority(sample)

        stages = [time_stage(f"replay sample + unpack (batch {batch_size})", lambda: expand(buffer.sample()), repeats),
                  time_stage(f"replay sample + one DQN update (batch {batch_size})", update, max(3, repeats // 3))]
    return stages


TRANSITION_STAGES = ("render", "perceive", "visibility", "push", "grasp")
"""The env's per-stage wall times (``EpisodeState.wall_s``) reported per transition."""


def training_env(seed: int):
    """The training episode env (12 YCB objects, targets under 90 % visible) from scene ``seed`` on."""
    from aer.episode.env import AEReorientEnv
    from aer.learning.train_config import TrainConfig

    return AEReorientEnv(TrainConfig().episode, seed=seed)


class RandomValidPush:
    """A policy for throughput runs: :func:`aer.learning.policies.random_push` as a TensorDict module (``action`` set)."""

    def __init__(self, seed: int = 0):
        import numpy as np

        self.rng = np.random.default_rng(seed)

    def __call__(self, td):
        import torch

        from aer.learning.policies import random_push

        td["action"] = torch.tensor(random_push(td["action_mask"].reshape(-1), self.rng))
        return td


def transition_stages(transitions: int, first_seed: int = seeds.BENCHMARK.first) -> tuple[list[StageTiming], dict]:
    """Time ``transitions`` push transitions of the training env (heuristic pushes) and their stages.

    Rows: the env step (one push: push, render, perceive, visibility, grasp attempt, and after a failed
    grasp a second look), each stage per step, the policy-free reset (new scene) per episode, and the
    transition cost with resets shared out. Also returns the process's resident memory, MiB."""
    import numpy as np
    import torch

    from aer.learning.policies import heuristic_push

    env = training_env(first_seed)
    rng = np.random.default_rng(0)
    rss_built = rss_mib()
    steps, resets, stages = [], [], {name: [] for name in TRANSITION_STAGES}
    start = time.perf_counter()
    td = env.reset()
    resets.append(time.perf_counter() - start)
    while len(steps) < transitions:
        if bool(td["done"]):
            tick = time.perf_counter()
            td = env.reset()
            resets.append(time.perf_counter() - tick)
        before = dict(env.state.wall_s)
        td["action"] = torch.tensor(heuristic_push(td["height"], td["target_mask"], td["action_mask"], rng))
        tick = time.perf_counter()
        td = env.step(td)["next"]
        steps.append(time.perf_counter() - tick)
        for name in TRANSITION_STAGES:
            stages[name].append(env.state.wall_s.get(name, 0.0) - before.get(name, 0.0))
    total = time.perf_counter() - start
    env.close()
    ms = lambda values: [1e3 * v for v in values]  # noqa: E731
    rows = [summarize("env step = one push transition (no reset)", ms(steps))]
    rows += [summarize(f"  of which {name}", ms(values)) for name, values in stages.items()]
    per_transition_ms = 1e3 * total / len(steps)
    rows += [
        summarize(f"reset: new scene (rebuild, pile, target draw, first render; {len(resets)} episodes)", ms(resets)),
        StageTiming("whole transition, resets shared out (goal 1000 ms)", per_transition_ms, per_transition_ms, per_transition_ms,
                    len(steps), 1000.0, limit=_transition_limit(steps, stages, resets)),
    ]
    memory = {"rss_after_env_build_mib": rss_built, "rss_after_transitions_mib": rss_mib()}
    return rows, memory


def _transition_limit(steps: list[float], stages: dict[str, list[float]], resets: list[float]) -> str:
    """Where a transition's time goes (seconds in, sentence out), for the report."""
    step_ms = 1e3 * float(np.median(steps))
    push_ms, grasp_ms = (1e3 * float(np.median(stages[name])) for name in ("push", "grasp"))
    reset_share_ms = 1e3 * sum(resets) / len(steps)
    return (
        f"push ({push_ms:.0f} ms) and grasp attempt ({grasp_ms:.0f} ms) take {100 * (push_ms + grasp_ms) / step_ms:.0f} % of the "
        f"median step ({step_ms:.0f} ms), and new scenes add {reset_share_ms:.0f} ms per transition: the paper's "
        "reward tries a grasp after every push, and every episode rebuilds its pile; each of these changes the episodes "
        "behind Table 1, so neither was cut."
    )


def collection_throughput(workers: int, transitions: int, first_seed: int = seeds.BENCHMARK.first + 10_000) -> float:
    """Transitions per minute of TorchRL's ``MultiAsyncCollector`` with ``workers`` env processes (random
    valid pushes), timed after the first ``2 x workers`` transitions (process start-up and first renders excluded)."""
    import torch.multiprocessing
    from torchrl.collectors import MultiAsyncCollector

    # the default "file_descriptor" strategy fails here to hand an empty storage to a worker ("unable to resize file")
    torch.multiprocessing.set_sharing_strategy("file_system")
    collector = MultiAsyncCollector(
        [training_env] * workers, RandomValidPush(), frames_per_batch=1, total_frames=-1,
        create_env_kwargs=[{"seed": first_seed + 10_000 * i} for i in range(workers)],
    )
    warmup, received, start = 2 * workers, 0, 0.0
    try:
        for _ in collector:
            received += 1
            if received == warmup:  # every worker has built its env and delivered
                start = time.perf_counter()
            if received >= warmup + transitions:
                break
        elapsed = time.perf_counter() - start
    finally:
        collector.shutdown()
    return 60.0 * transitions / elapsed


def collection_stages(workers: tuple[int, ...], transitions: int) -> list[StageTiming]:
    """One row per worker count: milliseconds per transition (``60000 / transitions per minute``, the
    throughput is in the name), then the speed-up of the largest count over one worker (goal >= 1.6x)."""
    per_minute = {k: collection_throughput(k, transitions) for k in workers}
    rows = [StageTiming(f"{k} worker(s): {tpm:.1f} transitions/min", 6e4 / tpm, 6e4 / tpm, 6e4 / tpm, transitions) for k, tpm in per_minute.items()]
    if 1 in per_minute and max(workers) > 1:
        ratio = per_minute[max(workers)] / per_minute[1]
        limit = (
            f"{max(workers)} env workers on {cpu_count()} cores share them with the collector's own process (policy, "
            "batches) and the renderer's threads; each count is one run of "
            f"{transitions} transitions, so the ratio moves by a few hundredths between runs."
        )
        rows.append(StageTiming(f"speed-up {max(workers)} workers / 1 (x, goal >= 1.6x)", ratio, ratio, ratio, 1, 1.6,
                                higher_is_better=True, limit=limit))
    return rows
