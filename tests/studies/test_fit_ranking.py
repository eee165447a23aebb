"""studies.fit_ranking.study (python -m studies.fit_ranking): the refusals before any reset (the fit itself runs at the
end of the slow push-ranking test, on the pushes it made)."""

import json

import pytest

from aer.config import ConfigError
from studies.fit_ranking.study import FitConfig, main


def test_fitting_on_piles_it_is_then_tested_on_is_refused(tmp_path):
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"config": {"train_config": "configs/train_debug.yaml"}, "piles": [{"seed": 300000, "visibility": 0.5, "pushes": []}]}))
    with pytest.raises(ConfigError, match="share piles"):
        main(FitConfig(train_reports=(report,), test_reports=(report,), out=tmp_path / "fit"))
    other = tmp_path / "other.json"  # other piles, but another episode config
    other.write_text(json.dumps({"config": {"train_config": "configs/train.yaml"}, "piles": [{"seed": 300001, "visibility": 0.5, "pushes": []}]}))
    with pytest.raises(ConfigError, match="need one episode config"):
        main(FitConfig(train_reports=(other,), test_reports=(report,), out=tmp_path / "fit"))
    assert sorted(tmp_path.iterdir()) == sorted([report, other])
