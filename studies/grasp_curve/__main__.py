"""studies/grasp_curve/report.md: the visibility-to-grasp-success curve of the push dataset, fitted on
half of its real grasp attempts (even pile seeds) and scored on the other half (studies.grasp_curve.study).

    python -m studies.grasp_curve
"""

from pathlib import Path

from aer.preflight import require_repo_root

DATASET = Path("data/push_data")

if __name__ == "__main__":
    require_repo_root()
    from aer.pushdata.dataset import PushDataset
    from studies.grasp_curve.study import write_calibration

    print(write_calibration(PushDataset(DATASET), Path("studies/grasp_curve/report.md"), "python -m studies.grasp_curve"))
