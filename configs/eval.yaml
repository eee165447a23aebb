# The evaluation's defaults, spelled out (Table 1: 100 random 12-object piles). Fields:
# aer/evaluation/runner.py:EvalConfig. E.g. python scripts/evaluate.py --config configs/eval.yaml --method heuristic
method: none
scenes: random
episodes: 100
first_seed: 0
workers: 1
episode:  # aer/episode/config.py:EpisodeConfig; a section set here starts from that class's defaults
  task:  # tasks/clutter.py:ClutterConfig (incl. suction: tasks/agent.py:SuctionConfig)
    num_objects: 12
    asset_set: ycb
    target_visibility_range: [0.01, 1.0]
  max_pushes: 10
  estimate_grasp_pose: true  # placing needs the grasp in the object's frame
  pose_estimation:  # aer/vision/pose_estimation.py:PoseEstimationConfig, the grasp-time estimate
    method: icp
place:  # aer/skills/place_config.py:PlaceConfig
  intermediate_clearance_m: 0.01
intermediate_release: true
lookahead:  # aer/episode/lookahead.py:LookaheadConfig (method: lookahead, privileged)
  candidates: 8
model: results/learned/model.pt
out_dir: results/eval
video_episodes: []
video_every: 5
episode_timeout_s: 1800.0
