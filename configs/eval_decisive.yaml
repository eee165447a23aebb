# Issue 37's split where pushes decide: piles of 12 objects whose target starts 1-5 % visible and a budget of
# 2 pushes, chosen on the validation twin (studies/decisive_split/README.md: with 2 pushes random places 59 %,
# the privileged lookahead 95 %, +36 points [25.4, 46.0] on 100 piles). The paper's protocol (configs/eval.yaml)
# is unchanged. Differences from EvalConfig's defaults only:
#   python scripts/evaluate.py --config configs/eval_decisive.yaml --method random
# The test split (tasks/scenes/decisive: 100 piles from aer.seeds.DECISIVE, the same band) only reports, once, with
# every method at one commit: python scripts/evaluate.py --config configs/eval_decisive.yaml --scenes decisive --method M
scenes: decisive_val
episode:
  max_pushes: 2
