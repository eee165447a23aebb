"""Make scene files: settled piles whose target visibility lies in a band (default: challenging, < 20 %).

    python scripts/make_scenes.py --scene-set occluded             # a shipped set (aer.evaluation.scenes.SCENE_SETS)
    python scripts/make_scenes.py --count 20 --first-seed 1000 --out-dir runs/my_scenes --prefix hard
"""

from aer.preflight import preflight, require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from tqdm import tqdm

    from aer.config import parse_cli
    from aer.evaluation.scenes import MakeScenesConfig, make_scenes, resolved

    config = resolved(parse_cli(MakeScenesConfig, description=__doc__))
    preflight(asset_set=config.asset_set)
    for path in tqdm(make_scenes(config), total=config.count, desc="scenes", unit="scene"):
        tqdm.write(str(path))
