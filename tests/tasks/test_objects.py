"""The object catalogue's symmetries as measured from the meshes of the YCB set in use."""

from pathlib import Path

import mani_skill
import pytest

from aer_tasks.objects import CATALOGUE, HALF_TURN_TOLERANCE_M, _half_turn_deviation, yaw_symmetry

SHARED_SET = "shared" in Path(mani_skill.ASSET_DIR).resolve().parts
"""Whether the YCB set in use is ``../shared/maniskill`` (spoutless one-colour mustard bottle)."""


@pytest.mark.parametrize("model_id", ["019_pitcher_base", "021_bleach_cleanser", "035_power_drill"])
def test_a_handle_spout_or_nozzle_breaks_the_half_turn(model_id):
    assert _half_turn_deviation(model_id) > 0.02
    assert yaw_symmetry(model_id, "ycb") == 1


@pytest.mark.skipif(not SHARED_SET, reason="the full YCB download's mustard bottle has its spout")
def test_the_shared_sets_mustard_bottle_maps_onto_itself_under_a_half_turn():
    assert _half_turn_deviation("006_mustard_bottle") < HALF_TURN_TOLERANCE_M
    assert yaw_symmetry("006_mustard_bottle", "ycb") == 2


def test_declared_orders_stand_for_boxes_and_proxies():
    for model_id in ("003_cracker_box", "004_sugar_box", "036_wood_block"):
        assert yaw_symmetry(model_id, "ycb") == CATALOGUE[model_id].yaw_symmetry
    assert all(yaw_symmetry(m, "proxy") == c.yaw_symmetry for m, c in CATALOGUE.items())
