"""The weights the package ships: each has its model card, loads with the loader of its format,
and the stacking weights build a column greedily in a real stacking cell."""

from pathlib import Path

import pytest

from drake_manip.live_results import sha256
from drake_manip.models import romannet, weights
from drake_manip.rl.evaluation import EvalSettings, run_test

PRETRAINED = Path(weights.__file__).parent / "pretrained"
LOADERS = {weights.FORMAT: weights.load_grconvnet, romannet.FORMAT: romannet.load_romannet}
SHIPPED = sorted(PRETRAINED.glob("*.safetensors"))


def test_the_package_ships_grasping_clutter_and_stacking_weights():
    assert {p.stem for p in SHIPPED} >= {"grconvnet_v2_rgbd_drake", "romannet_clutter", "romannet_stacking"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_weights_load_and_their_card_names_their_digest(path):
    card = path.with_suffix(".md")
    assert card.is_file(), f"{path.name} has no model card {card.name}"
    assert sha256(path) in card.read_text(), f"{card.name} does not name the SHA-256 of {path.name}"
    for outside in ("results/", "tools/", "diagnostics"):  # a card travels with the wheel, these do not
        assert outside not in card.read_text(), f"{card.name} cites {outside!r}, which is not installed"
    LOADERS[weights.read_safetensors(path)[0]["format"]](path)


def test_shipped_stacking_weights_stack_two_cubes_in_two_actions_on_the_first_test_scene(one_torch_thread):
    """run_test sets one torch thread, as every test run does; the fixture restores the count."""
    settings = EvalSettings(weights=PRETRAINED / "romannet_stacking.safetensors", task="stacking", num_objects=10,
                            object_set=None, goal_height=2, max_actions=None, seed=0)
    log = run_test(settings, (None, 0))
    assert (log.primitives, log.successes, log.done_reason) == (["pick", "place"], [True, True], "task_done")
