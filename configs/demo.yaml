# The demo's embedded default, spelled out. Fields: aer/evaluation/demo.py:DemoConfig.
method: learned
model: results/learned/model.pt
seed: 59
scene_file: null
episode:  # aer/episode/config.py:EpisodeConfig; a section set here starts from that class's defaults
  task:  # tasks/clutter.py:ClutterConfig
    num_objects: 12
    asset_set: ycb
  max_pushes: 10
  estimate_grasp_pose: true  # placing needs the grasp in the object's frame
place: {}  # aer/skills/place_config.py:PlaceConfig
video_every: 5
runs_root: runs
