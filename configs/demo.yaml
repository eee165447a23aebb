# The demo's embedded default, spelled out. Fields: aer/evaluation/demo.py:DemoConfig.
method: learned
model: results/learned/model.pt
seed: 59
scene_file: null
asset_set: ycb
num_objects: 12
max_pushes: 10
video_every: 5
runs_root: runs
