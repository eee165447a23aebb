"""results/push_data/grasp_curve.md: the visibility-to-grasp-success curve of the push dataset, fitted on
half of its real grasp attempts (even pile seeds) and scored on the other half (aer.diagnostics.grasp_curve).

    python scripts/grasp_curve.py
"""

from pathlib import Path

from aer.preflight import require_repo_root

DATASET = Path("results/push_data")

if __name__ == "__main__":
    require_repo_root()
    from aer.diagnostics.grasp_curve import write_calibration
    from aer.pushdata.dataset import PushDataset

    print(write_calibration(PushDataset(DATASET), DATASET / "grasp_curve.md", "python scripts/grasp_curve.py"))
