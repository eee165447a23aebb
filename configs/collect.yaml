# The branching push dataset (fields: aer/pushdata/collect.py:CollectConfig, whose defaults are these values).
# python scripts/collect_pushes.py --config configs/collect.yaml  (resumable: run it again to continue)
name: collect
out_dir: data/push_data
first_seed: 600000  # aer.seeds.PUSH_DATA, a training range
piles: 750  # about 1.4 decision points a pile (most end in a grasp): ~1,000 start states, ~10,000 pushes
decisions_per_pile: 3
pushes_per_decision: 10
workers: 2
episode:  # aer/episode/config.py:EpisodeConfig: training's scenes
  task:
    num_objects: 12
    asset_set: ycb
    target_visibility_range: [0.01, 0.9]
branching:  # aer/episode/branching.py:BranchingConfig
  restore: fresh_physx
  alone_reuse_m: 0.001
  alone_reuse_deg: 0.5
  free_motion: simulated  # every move simulated: 'teleported' costs 27 % less a branch but mislabels 19 % of pushes (studies/teleport/report.md)
