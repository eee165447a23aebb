# Supervised pre-training of the push FCN on the push dataset: PretrainConfig's defaults
# (aer/learning/pretrain.py), which this preset names and does not change; `--help` lists every field.
# python scripts/pretrain.py --config configs/pretrain.yaml  (resumable: --resume runs/pretrain__0__<time>)
{}
