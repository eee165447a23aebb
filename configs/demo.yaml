# The demo's embedded default, spelled out. Fields: aer/demo.py:DemoConfig.
seed: 5
asset_set: ycb
num_objects: 12
video_every: 5
runs_root: runs
