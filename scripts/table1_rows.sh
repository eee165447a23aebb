#!/usr/bin/env bash
# Every row of Table 1 (results/table1.md) from the checkout it runs in, two rows at a time with one worker
# each, in the order the headline needs them: per setting learned and random first, then lookahead and none,
# then heuristic. Resumable: run it again after an interruption and each row runs only the episodes its
# JSONL lacks. Run it from a frozen worktree of one commit, so that every record names that commit:
#
#   git worktree add ../table1 <commit> && cd ../table1
#   bash scripts/table1_rows.sh ../main/results/eval_<commit>
#   python scripts/make_table.py --eval-dir ../main/results/eval_<commit>   (the table from those records)
#
# About 8 hours of a 2-core machine in all at 9e3c580 (results/eval/README.md gives each row's wall time).
set -euo pipefail
OUT=${1:?usage: bash scripts/table1_rows.sh OUT_DIR (the folder of the JSONL records)}
PYTHON=${PYTHON:-python}
METHODS=(learned random lookahead none heuristic)
SETTINGS=(
  "--scenes occluded --video-episodes 0 1"
  "--config configs/eval_decisive.yaml --scenes decisive --video-episodes 0 1"
  "--scenes challenging30 --video-episodes 0 1"
  "--scenes challenging --video-episodes 0 1"
  "--scenes random --episodes 100 --video-episodes 2"
)
rows() {  # one line per row: evaluate.py's arguments
  for setting in "${SETTINGS[@]}"; do
    for method in "${METHODS[@]}"; do
      echo "--method $method $setting"
    done
  done
  echo "--method none --scenes random --episodes 50 --episode.task.num-objects 6"  # Fig. 1's 6-object piles
}
mkdir -p "$OUT"
# shellcheck disable=SC2016  # $0 and $@ belong to the inner shell
rows | xargs -P 2 -L 1 bash -c '"$0" scripts/evaluate.py --workers 1 --out-dir "$1" "${@:2}"' "$PYTHON" "$OUT"
