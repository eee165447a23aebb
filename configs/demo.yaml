# The demo: DemoConfig's defaults (aer/evaluation/demo.py: the learned policy, results/learned/model.pt,
# pile 59), which this preset names and does not change. A preset states only what differs from the
# defaults; `python scripts/demo.py --help` lists every field.
{}
