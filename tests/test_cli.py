"""The ``lfd`` command as a user types it."""

import subprocess

import pytest

from tests.conftest import LFD


def lfd(*args, cwd=None):
    return subprocess.run([*LFD, *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_scene_show_writes_a_self_contained_page_and_pictures(tmp_path):
    html, png = tmp_path / "scene.html", tmp_path / "scene.png"
    run = lfd("scene", "show", "--html", str(html), "--png", str(png))
    assert run.returncode == 0, run.stderr
    page = html.read_text()
    assert "<html" in page.lower() and "meshcat" in page.lower()
    # Self-contained: the scene data is embedded, no script is fetched from the web.
    assert "src=\"http" not in page
    assert len(page) > 100_000
    assert png.stat().st_size > 10_000


def test_bad_scenario_is_refused_with_the_field_named(tmp_path):
    scene = tmp_path / "scene.yaml"
    scene.write_text("parts:\n  black_part: {xy: [0.62, -0.38], yaw_deg: 0, colour: red}\n")
    run = lfd("scene", "show", "--scenario", str(scene), "--html", str(tmp_path / "x.html"))
    assert run.returncode == 2
    assert "parts.black_part" in run.stderr and "unknown key 'colour'" in run.stderr
    assert not (tmp_path / "x.html").exists()


@pytest.mark.slow
def test_sim_pick_place_reports_the_placement(tmp_path):
    run = lfd("sim", "pick-place", "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr
    import json

    summary = json.loads((tmp_path / "pick_place.json").read_text())
    assert summary["placement_error_mm"] < 3.0 and summary["placement_error_deg"] < 2.0
    assert (tmp_path / "pick_place.html").stat().st_size > 100_000


def test_drakes_messages_go_to_the_log_unless_verbose(tmp_path, monkeypatch, capsys):
    """What a user reads is what they need: no 'Meshcat listening at ...' for a page that
    serves nothing, no warning about deformable contact; both in lfd.log beside the
    database, and on the console with --verbose."""
    from lfd.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["scene", "show", "--html", "scene.html"]) == 0
    quiet = capsys.readouterr()
    assert "wrote scene.html" in quiet.out
    assert "Meshcat" not in quiet.err and "half spaces" not in quiet.err, quiet.err
    # (Drake warns of half spaces once a process: lfd run's test sees that one in its log.)
    assert "Meshcat listening" in (tmp_path / "lfd.log").read_text()
    assert main(["scene", "show", "--html", "again.html", "--verbose"]) == 0
    assert "Meshcat listening" in capsys.readouterr().err


def test_a_user_error_is_a_message_and_status_2(tmp_path, capsys):
    from lfd.cli import main

    assert main(["plan", "--db", str(tmp_path / "none.db"), "--out", str(tmp_path / "plan")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lfd: error: ") and "no robot database there" in err and "Traceback" not in err
    assert not (tmp_path / "none.db").exists() and not (tmp_path / "plan").exists()
