# The demo's embedded default, spelled out. Fields: aer/demo.py:DemoConfig.
seed: 0
asset_set: ycb
num_objects: 12
runs_root: runs
