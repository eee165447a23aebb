# The demo: DemoConfig's defaults (aer/evaluation/demo.py: the learned policy, results/learned/model.pt,
# the validation pile tasks/scenes/occluded_val/occluded_val_08_seed310008.json), which this preset names
# and does not change. A preset states only what differs from the defaults; `python scripts/demo.py --help`
# lists every field.
{}
