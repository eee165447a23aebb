"""studies.push_ranking.study (python -m studies.push_ranking): several real pushes from one reset state, their gains,
summary and report; at the end of the slow run, fitting the FCN to them (python -m studies.fit_ranking)."""

import json
import subprocess
import sys

import pytest

from aer.preflight import REPO_ROOT
from studies.push_ranking import study as push_ranking
from studies.push_ranking.study import RankingConfig, _seed_ranges, main, summarize, write_report


def push(kind, q, gain, executed=True):
    return {"kind": kind, "action": 0, "q": q, "gain": gain, "reward": 0.0, "executed": executed, "status": "ok", "same_start": True}


def test_summary_separates_kinds_spreads_and_ranking():
    piles = [
        {"seed": 1, "visibility": 0.2, "pushes": [push("greedy", 3.0, 0.30), push("heuristic", 2.0, 0.20), push("random", 1.0, 0.10),
                                                   push("random", 0.5, 0.00), push("random", 0.0, 0.0, executed=False)]},
        {"seed": 2, "visibility": 0.5, "pushes": [push("greedy", 3.0, 0.10), push("heuristic", 2.0, 0.30), push("random", 1.0, 0.50),
                                                   push("random", 0.0, 0.70)]},
    ]
    summary = summarize(piles)
    assert summary["pushes"] == 9 and summary["executed"] == 8 and summary["all_starts_identical"]
    assert summary["mean_gain"]["greedy"] == pytest.approx(0.20) and summary["mean_gain"]["random"] == pytest.approx(0.325)
    assert summary["executed_by_kind"] == {"greedy": 2, "heuristic": 2, "random": 4}
    assert summary["random_gain_sd_within_pile"] == pytest.approx((0.0707 + 0.1414) / 2, abs=1e-4)  # gains 0.1 and 0.2 apart
    assert summary["random_gain_sd_between_piles"] == pytest.approx(0.3889, abs=1e-4)  # pile means 0.05 and 0.60
    assert summary["q_gain_rank_correlation"] == {"mean": pytest.approx(0.0), "piles": 2}  # +1 in pile 1, -1 in pile 2
    greedy = summary["paired_vs_random"]["greedy"]  # 0.30 - 0.05 and 0.10 - 0.60
    assert greedy["piles"] == 2 and greedy["mean"] == pytest.approx(-0.125) and greedy["low"] < -0.5 < 0.25 < greedy["high"]
    top = summary["highest_q"]  # the greedy push has the highest Q in both piles: gains 0.30 and 0.10
    assert top["piles"] == 2 and top["gain"] == pytest.approx(0.20)
    assert top["pile_mean_gain"] == pytest.approx((0.15 + 0.40) / 2) and top["pile_best_gain"] == pytest.approx((0.30 + 0.70) / 2)
    assert top["minus_pile_mean"]["mean"] == pytest.approx((0.15 - 0.30) / 2)


def test_seed_ranges_name_runs_of_consecutive_seeds():
    assert _seed_ranges([300000, 300001, 300002, 300100, 300130, 300131]) == "300000-300002, 300100, 300130-300131"


def test_a_report_name_may_hold_dots(tmp_path):
    model = tmp_path / "model.pt"
    model.write_bytes(b"")
    piles = [{"seed": 7, "visibility": 0.5, "scenes_skipped": 0, "pushes": [push("greedy", 1.0, 0.1), push("random", 0.0, 0.0)]}]
    write_report(RankingConfig(model=model, out=tmp_path / "gamma_0.5"), piles, summarize(piles))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gamma_0.5.json", "gamma_0.5.md", "model.pt"]
    assert "seeds 7:" in (tmp_path / "gamma_0.5.md").read_text()


def test_the_report_writes_its_config_with_its_values_types(tmp_path):
    model = tmp_path / "model.pt"
    model.write_bytes(b"")
    reports = (tmp_path / "a.json", tmp_path / "b.json")
    for report in reports:
        report.write_text("{}")
    piles = [{"seed": 7, "visibility": 0.5, "scenes_skipped": 0, "pushes": [push("greedy", 1.0, 0.1), push("random", 0.0, 0.0)]}]
    write_report(RankingConfig(model=model, rescore=reports, out=tmp_path / "report"), piles, summarize(piles))
    config = json.loads((tmp_path / "report.json").read_text())["config"]
    assert config == {"model": str(model), "train_config": "configs/train.yaml", "first_seed": 300000, "piles": 30, "random_pushes": 8,
                      "out": str(tmp_path / "report"), "rescore": [str(r) for r in reports]}  # paths as paths, numbers as numbers


def test_a_rescored_report_records_the_training_config_of_the_reports_it_read(tmp_path, monkeypatch):
    from aer.learning.fcn import FCNConfig, PushFCN
    from aer.learning.model_io import save_model

    class NoEnv:  # no pile to reset: the env is never stepped
        def __init__(self, *args, **kwargs):
            pass

        def close(self):
            pass

    monkeypatch.setattr(push_ranking, "AEReorientEnv", NoEnv)
    monkeypatch.setattr("aer.preflight.preflight", lambda **kwargs: None)
    network = FCNConfig(width=8, groups=4)
    save_model(PushFCN(network), network, tmp_path / "model.pt")
    report = tmp_path / "debug.json"
    report.write_text(json.dumps({"config": {"train_config": "configs/train_debug.yaml"}, "piles": []}))
    main(RankingConfig(model=tmp_path / "model.pt", rescore=(report,), out=tmp_path / "rescored"))
    config = json.loads((tmp_path / "rescored.json").read_text())["config"]
    assert config["train_config"] == "configs/train_debug.yaml" and config["rescore"] == [str(report)]


def test_rescoring_reports_of_different_episode_configs_is_refused_before_any_reset(tmp_path):
    from aer.config import ConfigError
    from aer.learning.fcn import FCNConfig, PushFCN
    from aer.learning.model_io import save_model

    network = FCNConfig(width=8, groups=4)
    save_model(PushFCN(network), network, tmp_path / "model.pt")
    reports = []
    for name in ("train", "train_debug"):
        reports.append(tmp_path / f"{name}.json")
        reports[-1].write_text(json.dumps({"config": {"train_config": f"configs/{name}.yaml"}, "piles": []}))
    with pytest.raises(ConfigError, match="different episode configs"):
        main(RankingConfig(model=tmp_path / "model.pt", rescore=tuple(reports), out=tmp_path / "out"))
    assert not (tmp_path / "out.json").exists()


@pytest.mark.slow
@pytest.mark.render
def test_every_candidate_push_starts_from_the_same_reset_state(tmp_path):
    import torch

    from aer.learning.fcn import FCNConfig, PushFCN
    from aer.learning.model_io import load_model, save_model

    torch.manual_seed(0)
    network = FCNConfig(width=8, groups=4, directions="channels")  # the study's bookkeeping is under test, not the mode: the cheap one
    save_model(PushFCN(network), network, tmp_path / "model.pt")
    cmd = [sys.executable, "-m", "studies.push_ranking", "--model", str(tmp_path / "model.pt"), "--train-config", "configs/train_debug.yaml",
           "--first-seed", "300000", "--piles", "2", "--random-pushes", "2", "--out", str(tmp_path / "report")]
    done = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((tmp_path / "report.json").read_text())
    pushes = report["piles"][0]["pushes"]
    assert [p["kind"] for p in pushes] == ["greedy", "heuristic", "random", "random"]
    assert all(p["same_start"] for p in pushes)  # the reset replays the pile exactly, push after push
    greedy_q = pushes[0]["q"]
    assert all(p["q"] <= greedy_q + 1e-6 for p in pushes)  # the greedy push has the highest Q of the valid ones
    assert all(-1 <= p["gain"] <= 1 for p in pushes) and report["summary"]["pushes"] == 8
    assert "| greedy |" in (tmp_path / "report.md").read_text()

    rescore = [sys.executable, "-m", "studies.push_ranking", "--rescore", str(tmp_path / "report.json")]
    done = subprocess.run(rescore + ["--model", str(tmp_path / "model.pt"), "--out", str(tmp_path / "same")], cwd=REPO_ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    same_report = json.loads((tmp_path / "same.json").read_text())
    assert same_report["config"]["train_config"] == "configs/train_debug.yaml"  # the config the rescored report ran, not the default
    same = same_report["piles"][0]["pushes"]
    assert [p["q"] for p in same] == pytest.approx([p["q"] for p in pushes], abs=1e-6)  # the reset start state, seen again
    save_model(PushFCN(network), network, tmp_path / "other.pt")  # fresh weights
    done = subprocess.run(rescore + ["--model", str(tmp_path / "other.pt"), "--out", str(tmp_path / "other")], cwd=REPO_ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    other = json.loads((tmp_path / "other.json").read_text())["piles"][0]["pushes"]
    assert [p["gain"] for p in other] == [p["gain"] for p in pushes] and [p["q"] for p in other] != pytest.approx([p["q"] for p in pushes], abs=1e-6)

    # fit_ranking: fit on the first pile's pushes, rank the second pile's
    for name, piles in (("train", report["piles"][:1]), ("test", report["piles"][1:])):
        (tmp_path / f"{name}.json").write_text(json.dumps({**report, "piles": piles}))
    cmd = [sys.executable, "-m", "studies.fit_ranking", "--train-reports", str(tmp_path / "train.json"), "--test-reports", str(tmp_path / "test.json"),
           "--train-config", "configs/train_debug.yaml", "--updates", "10", "--out", str(tmp_path / "fit")]
    done = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    fitted = json.loads((tmp_path / "fit.json").read_text())
    assert fitted["config"]["train_config"] == "configs/train_debug.yaml" and fitted["config"]["rescore"] == [str(tmp_path / "test.json")]
    executed = [p for p in pushes if p["executed"]]
    assert fitted["fit"]["train_pushes"] == len(executed) and fitted["fit"]["train_states"] == 1 and fitted["fit"]["updates"] == 10
    assert fitted["fit"]["train_loss_after"] < fitted["fit"]["train_loss_before"]  # it fitted the pushes' rewards
    test_pile = report["piles"][1]
    assert [p["seed"] for p in fitted["piles"]] == [test_pile["seed"]]
    assert [p["gain"] for p in fitted["piles"][0]["pushes"]] == [p["gain"] for p in test_pile["pushes"]]
    assert load_model(tmp_path / "fit.pt").config == FCNConfig(width=8, groups=4)
    assert "fitted by `python -m studies.fit_ranking" in (tmp_path / "fit.md").read_text()
