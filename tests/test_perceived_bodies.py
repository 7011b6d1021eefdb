"""Each part's identity kept through execution: perception may take one of two identical
parts for the other, and the simulator then carries, fastens, measures and records the
body it saw as the part it took it for (workcell/perceived_bodies.py, the station's
``bodies``). The two pegs (models/assembly/two_pegs.yaml) go to goals that are not each
other's twins by the plate's half-turn, and lie in each other's demonstrated places; the
gripper's side parts likewise (models/scenarios/swapped_sides.yaml)."""

import json
import os
import shutil
import subprocess
from dataclasses import replace

import pytest

from models import MODELS_DIR
from tests.conftest import LFD, _only_demos
from workcell import load_scenario
from workcell.perceived_bodies import BODY_MATCH_TOLERANCE_M, BodyMatchError, bodies_perceived
from workcell.scenario import CHANGED_SCENARIO
from workcell.station import booked_identities, part_start_pose

PEGS = MODELS_DIR / "scenarios" / "two_pegs"
SWAPPED_SIDES = MODELS_DIR / "scenarios" / "swapped_sides.yaml"
PEG_DEMOS = 6
# The default run's placements against the demos (mm) and its simulated time, as before
# the parts were booked by the bodies they were perceived as.
DEFAULT_PLACEMENTS_MM = {"top_part": 0.118445333, "black_part": 0.415234739, "left_side_part": 0.363990385,
                         "right_side_part": 0.018248897}
DEFAULT_SIMULATED_S = 63.5625


def _centres(scenario) -> dict:
    return {name: part_start_pose(scenario, name).translation() for name in scenario.parts}


def test_each_perceived_part_is_the_body_nearest_where_it_was_seen():
    scenario = load_scenario(CHANGED_SCENARIO)
    centres = _centres(scenario)
    seen = {name: centre + [0.004, -0.003, 0.001] for name, centre in centres.items()}
    assert bodies_perceived(scenario, seen) == {name: name for name in scenario.parts}
    swapped = dict(seen, left_side_part=seen["right_side_part"], right_side_part=seen["left_side_part"])
    assert bodies_perceived(scenario, swapped) == dict({name: name for name in scenario.parts},
                                                       left_side_part="right_side_part",
                                                       right_side_part="left_side_part")


def test_a_part_seen_far_from_every_body_or_two_seen_at_one_are_refused_by_name():
    scenario = load_scenario(CHANGED_SCENARIO)
    centres = _centres(scenario)
    far = dict(centres, top_part=centres["top_part"] + [BODY_MATCH_TOLERANCE_M + 0.01, 0.0, 0.0])
    with pytest.raises(BodyMatchError, match="the part perceived as top_part lies 4.0 cm from the nearest part in "
                                             "the simulator \\(top_part; within 3 cm"):
        bodies_perceived(scenario, far)
    twice = dict(centres, right_side_part=centres["left_side_part"] + [0.005, 0.0, 0.0])
    with pytest.raises(BodyMatchError, match="the parts perceived as left_side_part and right_side_part are both "
                                             "nearest the body left_side_part"):
        bodies_perceived(scenario, twice)


def test_bodies_no_part_was_perceived_as_keep_their_names_or_take_those_left_over():
    names = ["plate", "peg_a", "peg_b", "peg_c"]
    assert booked_identities(names, {}) == {name: name for name in names}
    assert booked_identities(names, {"peg_a": "peg_b", "peg_b": "peg_a"}) == {
        "plate": "plate", "peg_a": "peg_b", "peg_b": "peg_a", "peg_c": "peg_c"}
    # peg_a seen as the body peg_b, peg_b as peg_c: the body peg_a is what is left, peg_c.
    assert booked_identities(names, {"peg_a": "peg_b", "peg_b": "peg_c"})["peg_a"] == "peg_c"
    with pytest.raises(ValueError, match="not one body each"):
        booked_identities(names, {"peg_a": "peg_b", "peg_b": "peg_b"})


def _lfd_run(folder, *args) -> subprocess.CompletedProcess:
    return subprocess.run(LFD + ["run", "--yes", *map(str, args)], cwd=folder, capture_output=True, text=True,
                          timeout=1500)


@pytest.fixture(scope="module")
def pegs_run(tmp_path_factory):
    """``lfd run --yes`` of the two pegs from nothing: (folder, process). While
    developing, ``LFD_TEST_PEGS_DEMOS=FILE`` puts a copy of a database with its demos
    there first (CI never sets it)."""
    folder = tmp_path_factory.mktemp("two_pegs")
    if os.environ.get("LFD_TEST_PEGS_DEMOS"):
        shutil.copy(os.environ["LFD_TEST_PEGS_DEMOS"], folder / "lfd.db")
        _only_demos(folder / "lfd.db")
    return folder, _lfd_run(folder, "--demos", PEG_DEMOS, "--demo-scenario", PEGS / "default.yaml",
                            "--scenario", PEGS / "changed.yaml")


def _assert_booked_as_perceived(run, summary: dict, perceived_as: dict) -> None:
    """Every part fastened at the goal of the part it was perceived as, its body named."""
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    execution = summary["execution"]
    assert {row["perceived_as"]: row["body"] for row in execution["perceived_as"]} == perceived_as
    for part, body in perceived_as.items():
        assert (f"the part perceived as {part} is the body {body}: identical parts, booked by where they were seen"
                in run.stdout), run.stdout[-3000:]
    for part, p in execution["placement"].items():
        # Against the goal of the part it was perceived as, before the human fastened it
        # there: a few mm, as the teachers placed it (the other peg's goal lies 10 cm away).
        assert p["fastened"] and p["demonstrated_mm"] < 2.0 and p["position_mm"] < 5.0, (part, p)
    assert execution["collisions"] == [] and execution["disturbed"] == [] and execution["success"]


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.from_nothing
@pytest.mark.xdist_group("two_pegs")
def test_two_identical_pegs_in_each_others_places_are_fastened_at_the_goals_they_were_seen_as(pegs_run):
    folder, run = pegs_run
    summary = json.loads((folder / "out" / "run.json").read_text())
    _assert_booked_as_perceived(run, summary, {"peg_a": "peg_b", "peg_b": "peg_a"})
    assert set(summary["execution"]["placement"]) == {"peg_a", "peg_b"}


@pytest.mark.slow
@pytest.mark.long
def test_the_side_parts_in_each_others_places_are_fastened_at_the_goals_they_were_seen_as(nine_demos, tmp_path):
    shutil.copy(nine_demos, tmp_path / "lfd.db")
    run = _lfd_run(tmp_path, "--scenario", SWAPPED_SIDES)
    summary = json.loads((tmp_path / "out" / "run.json").read_text())
    _assert_booked_as_perceived(run, summary, {"left_side_part": "right_side_part",
                                               "right_side_part": "left_side_part"})
    assert summary["stage"] == "executed"


@pytest.mark.slow
def test_the_default_run_is_booked_by_its_own_names_and_unchanged(first_run):
    folder, run = first_run
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    execution = json.loads((folder / "out" / "run.json").read_text())["execution"]
    assert "perceived_as" not in execution and "the part perceived as" not in run.stdout
    assert {part: round(p["demonstrated_mm"], 9) for part, p in execution["placement"].items()} == \
        DEFAULT_PLACEMENTS_MM
    assert round(execution["simulated_s"], 4) == DEFAULT_SIMULATED_S


def test_a_perceived_scene_names_only_the_parts_seen_as_another_body():
    from lfd.online import PerceivedScene, seen_as_other_bodies

    scene = PerceivedScene({}, [], [], None, None, bodies={"plate": "plate", "peg_a": "peg_b", "peg_b": "peg_a"})
    assert seen_as_other_bodies(scene) == {"peg_a": "peg_b", "peg_b": "peg_a"}
    assert seen_as_other_bodies(replace(scene, bodies={"plate": "plate"})) == {}
