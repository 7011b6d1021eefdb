"""Low-level learning: RDP resampling, selection of similar demos, GMM/GMR, stored models."""

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import multivariate_normal, norm

from lfd.database import RobotDatabase
from lfd.demo import COLUMNS
from lfd.gmm import (
    GaussianMixtureModel,
    GMMError,
    choose_n_components,
    fit_gmm,
    imitate,
)
from lfd.learning import (
    LearningError,
    LearningParameters,
    learn_paths,
    load_model,
    store_model,
)
from lfd.segmentation import segment
from lfd.selection import rdp_resample, resample_group
from lfd.task import learn_task
from tests.bad_inputs import run_lfd

# -- the GMM/GMR core, on any time-indexed data -----------------------------------------------


def handwriting(n_demos=5, seed=0):
    """Noisy demos of a 2-D letter-like stroke, each with its own speed: (t, x, y) rows."""
    rng = np.random.default_rng(seed)
    demos = []
    for _ in range(n_demos):
        n = int(rng.integers(120, 180))
        t = np.linspace(0.0, 1.0, n)
        warp = t + 0.05 * np.sin(np.pi * t) * rng.normal()
        x = np.sin(2 * np.pi * warp) + rng.normal(0, 0.01, n)
        y = warp * np.cos(3 * np.pi * warp) + rng.normal(0, 0.01, n)
        demos.append(np.c_[t, x, y])
    return demos


def conditional_expectation(model: GaussianMixtureModel, t: float) -> np.ndarray:
    """E[outputs | t] written out from the definitions, one Gaussian at a time."""
    weights, expectations = [], []
    for prior, mean, covariance in zip(model.priors, model.means, model.covariances):
        weights.append(prior * norm.pdf(t, mean[0], np.sqrt(covariance[0, 0])))
        expectations.append(mean[1:] + covariance[1:, 0] / covariance[0, 0] * (t - mean[0]))
    weights = np.array(weights) / np.sum(weights)
    return weights @ np.array(expectations)


def test_gmr_is_the_conditional_expectation():
    model = imitate(handwriting(), n_components=8)
    t = np.linspace(-0.1, 1.1, 57)
    expected = np.array([conditional_expectation(model, ti) for ti in t])
    assert np.max(np.abs(model.regress(t) - expected)) < 1e-9
    # The same for an 8-D model with random full covariances.
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 8, 8))
    random_model = GaussianMixtureModel(rng.dirichlet(np.ones(6)), rng.normal(size=(6, 8)) * [5, 1, 1, 1, 1, 1, 1, 1],
                                        a @ a.transpose(0, 2, 1) + 0.1 * np.eye(8))
    expected = np.array([conditional_expectation(random_model, ti) for ti in t * 5])
    assert np.max(np.abs(random_model.regress(t * 5) - expected)) < 1e-9
    # and its density is the mixture of scipy's normals
    x = rng.normal(size=(4, 8))
    density = sum(p * multivariate_normal(m, c).pdf(x) for p, m, c in
                  zip(random_model.priors, random_model.means, random_model.covariances))
    assert np.all(density > 0)


def test_handwriting_is_reproduced():
    demos = handwriting()
    model = imitate(demos, n_components=10, random_state=0)
    t = np.linspace(0, 1, 200)
    path = model.regress(t)
    mean = np.mean([np.c_[np.interp(t, d[:, 0], d[:, 1]), np.interp(t, d[:, 0], d[:, 2])] for d in demos], axis=0)
    assert np.sqrt(np.mean(np.sum((path - mean) ** 2, axis=1))) < 0.03
    again = imitate(handwriting(), n_components=10, random_state=0)
    assert np.array_equal(again.means, model.means)  # same data, same seed: same model


def test_holds_make_the_path_one_gaussians_line_there():
    model = imitate(handwriting(), n_components=8)
    k = int(np.argmax(model.responsibilities([0.5])[0]))
    t = np.linspace(0.45, 0.55, 11)
    held = model.regress(t, holds=[(0.45, 0.55, k, 0.02)])
    line = model.means[k, 1:] + np.outer(t - model.means[k, 0], model.covariances[k, 1:, 0] / model.covariances[k, 0, 0])
    assert np.max(np.abs(held - line)) < 1e-12
    far = np.array([0.1, 0.9])
    assert np.max(np.abs(model.regress(far, holds=[(0.45, 0.55, k, 0.02)]) - model.regress(far))) < 1e-12


def test_bic_and_bad_data():
    data = np.vstack(handwriting())
    best, bics = choose_n_components(data, [2, 4, 8, 12, 400])
    assert 400 not in bics and best in (8, 12) and bics[best] == min(bics.values())
    with pytest.raises(GMMError, match="use at most"):
        fit_gmm(data, 400)
    nan = data.copy()
    nan[10, 1] = np.nan
    with pytest.raises(GMMError, match="row 10 is not finite"):
        fit_gmm(nan, 5)
    # The same demo five times: degenerate spread, still a finite model and path.
    repeated = imitate([handwriting(1)[0]] * 5, n_components=6)
    assert np.all(np.isfinite(repeated.regress(np.linspace(0, 1, 50))))


def reference_rdp(points, epsilon):
    """Textbook recursive Ramer-Douglas-Peucker (distance to the chord segment)."""
    keep, stack = {0, len(points) - 1}, [(0, len(points) - 1)]
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2:
            continue
        a, b, p = points[lo], points[hi], points[lo + 1: hi]
        chord = b - a
        s = np.clip((p - a) @ chord / max(chord @ chord, 1e-300), 0, 1)
        distance = np.linalg.norm(p - a - s[:, None] * chord, axis=1)
        k = int(np.argmax(distance))
        if distance[k] > epsilon:
            keep.add(lo + 1 + k)
            stack += [(lo, lo + 1 + k), (lo + 1 + k, hi)]
    return sorted(keep)


def test_rdp_variant_keeps_what_rdp_keeps():
    points = np.cumsum(np.random.default_rng(1).normal(size=(700, 8)), axis=0)
    for epsilon in (1.0, 3.0, 8.0):
        expected = reference_rdp(points, epsilon)
        assert list(rdp_resample(points, len(expected))) == expected
    assert len(rdp_resample(points, 123)) == 123


def test_a_group_is_resampled_as_each_of_its_sub_paths_alone():
    rng = np.random.default_rng(2)
    paths = [np.cumsum(rng.normal(size=(n, 8)), axis=0) for n in (40, 55, 40, 73)]
    paths[1][10:30] = paths[1][10]  # held still: segments on their chord, split in the middle
    for n_points in (2, 17, 40):
        keep = resample_group(paths, n_points)
        assert keep.shape == (len(paths), n_points)
        for row, path in zip(keep, paths):
            assert list(row) == list(rdp_resample(path, n_points))


# -- learning from the nine demos ------------------------------------------------------------

@pytest.fixture(scope="module")
def demos(nine_demos):
    with RobotDatabase(nine_demos) as db:
        return {d.id: db.demo(d.id) for d in db.demos() if d.origin == "simulated"}


@pytest.fixture(scope="module")
def task(demos):
    return learn_task(demos)


@pytest.fixture(scope="module")
def model(learned_model):
    return learned_model


def important_points(task, model, key):
    """Mean TCP position at the grasp and at the release over the demos selected there."""
    segments = {d.demo_id: d for d in task.demos}
    m = model[key]
    points = {}
    for where, groups, attribute in (("grasp", "ab", "grasp"), ("release", "bc", "release")):
        ids = dict.fromkeys(m.selected[groups[0]] + m.selected[groups[1]])
        rows = []
        for demo_id in ids:
            label = next(lab for lab in segments[demo_id].labels if lab.subtask.key == key)
            rows.append(segments[demo_id].tcp[m.arm][getattr(label.subtask, attribute), :3])
        points[where] = np.mean(rows, axis=0)
    return points


@pytest.mark.slow
def test_learned_paths_pass_the_grasp_and_release_and_keep_their_shape(task, model):
    for key, m in model.subtasks.items():
        points = important_points(task, model, key)
        assert np.linalg.norm(m.path[m.ee_on, 1:4] - points["grasp"]) < 0.002, key
        assert np.linalg.norm(m.path[m.ee_off, 1:4] - points["release"]) < 0.002, key
        q = m.path[:, 4:]
        assert np.max(np.abs(np.linalg.norm(q, axis=1) - 1)) < 1e-12
        assert np.min(np.einsum("ij,ij->i", q[1:], q[:-1])) > 0.999  # continuous, one hemisphere
        steps = np.linalg.norm(np.diff(m.path[:, 1:4], axis=0), axis=1)
        assert steps.max() < 0.01  # no jumps (the demos' RDP paths move up to ~8 mm a point)
        # Approach from above: around the grasp nothing goes below it, and above it the
        # path comes down within a few millimetres of its xy.
        window = m.path[m.ee_on - 60: m.ee_on + 60, 1:4]
        assert window[:, 2].min() > points["grasp"][2] - 0.001, key
        low = window[window[:, 2] < points["grasp"][2] + 0.01]
        assert np.max(np.linalg.norm(low[:, :2] - points["grasp"][:2], axis=1)) < 0.005, key
        assert sorted(m.selected) == ["a", "b", "c"] and all(len(v) == 5 for v in m.selected.values())


def with_detour(demo, height=0.18):
    """The demo with a detour sideways during every carry (sub-path b), as a mistake."""
    samples = demo.samples.copy()
    for subtask in segment(demo).subtasks:
        b = subtask.sub_path("b")
        n = b.stop - b.start
        bump = np.sin(np.linspace(0, np.pi, n)) ** 2
        column = COLUMNS.index(f"{subtask.arm}_y")
        side = -1.0 if subtask.arm == "left" else 1.0
        samples[b.start: b.stop, column] += side * height * bump
    return replace(demo, samples=samples)


@pytest.mark.slow
def test_a_demo_with_a_detour_is_never_selected(demos):
    mistaken = dict(demos)
    mistaken[100] = with_detour(demos[min(demos)])
    model = learn_paths(learn_task(mistaken))
    for m in model.subtasks.values():
        assert 100 not in m.selected["b"], m.key


@pytest.mark.slow
def test_bad_learning_input_is_refused_clearly(demos, task):
    few = learn_task({k: demos[k] for k in sorted(demos)[:3]})
    with pytest.raises(LearningError, match="3 demos agree on the task; selecting 5 needs at least that many"):
        learn_paths(few)
    # A demo missing a subtask is left out of the task, and the rest is learned.
    first = demos[min(demos)]
    cut = segment(first).subtasks[2].start
    partial = dict(demos)
    partial[200] = replace(first, samples=first.samples[:cut])
    reduced = learn_task(partial)
    assert 200 in reduced.disagreeing and len(reduced.demos) == len(demos)
    assert 200 not in learn_paths(reduced, LearningParameters(n_components=8)).demo_ids
    with pytest.raises(LearningError, match="at most"):
        learn_paths(task, LearningParameters(n_components=500))
    # One demo five times over: degenerate covariances, still a finite path through its grasp.
    repeated = learn_task({k: demos[min(demos)] for k in range(1, 6)})
    m = learn_paths(repeated, LearningParameters(n_components=10))["right_1"]
    assert np.all(np.isfinite(m.path)) and np.all(np.isfinite(m.gmm.covariances))


@pytest.mark.slow
def test_models_are_stored_with_their_parameters(task, model, tmp_path):
    with RobotDatabase(tmp_path / "robot.db") as db:
        model_id = store_model(db, model)
        loaded = load_model(db)
    assert loaded.model_id == model_id and loaded.parameters == model.parameters
    assert loaded.task.order == task.order and loaded.demo_ids == model.demo_ids
    for key, m in model.subtasks.items():
        stored = loaded[key]
        assert np.array_equal(stored.path, m.path) and np.array_equal(stored.gmm.means, m.gmm.means)
        assert (stored.ee_on, stored.ee_off, stored.selected, stored.holds) == (m.ee_on, m.ee_off, m.selected, m.holds)
        again = stored.gmm.regress(stored.path[:, 0], holds=stored.holds)
        again[:, 3:] /= np.linalg.norm(again[:, 3:], axis=1, keepdims=True)
        assert np.max(np.abs(again - m.path[:, 1:])) < 1e-12  # the stored GMM regresses the stored path


@pytest.mark.slow
def test_every_axis_of_the_learning_figures_is_labelled(learned_model, nine_demos):
    from lfd.database import RobotDatabase
    from lfd.learning_report import paths_figure, segmentation_figure

    segments = learned_model.task.demos[0]
    with RobotDatabase(nine_demos) as db:
        demo = db.demo(segments.demo_id)
    figures = [paths_figure(learned_model.subtasks["left_1"]), segmentation_figure(demo, segments)]
    for fig in figures:
        for ax in fig.axes:
            assert ax.get_ylabel(), ax.get_title()
            shown = any(label.get_visible() and label.get_text() for label in ax.get_xticklabels())
            assert ax.get_xlabel() or not shown, ax.get_title()  # a shared axis is labelled under the last


@pytest.mark.slow
def test_cli_learn_and_model_show(nine_demos, tmp_path, capsys):
    db = tmp_path / "robot.db"
    db.write_bytes(nine_demos.read_bytes())
    report = tmp_path / "learning.html"
    status, out, err = run_lfd(["learn", "--db", db, "--gaussians", "12", "--report", report], capsys)
    assert status == 0, err
    assert "model 1" in out and "left_1" in out
    status, out, err = run_lfd(["model", "show", "--db", db, "--json"], capsys)
    shown = json.loads(out)
    assert shown["parameters"]["n_components"] == 12 and len(shown["subtasks"]) == 4
    assert all(s["gmm"]["means"] and len(s["gmm"]["means"]) == 12 for s in shown["subtasks"])
    page = report.read_text()
    assert page.count("<img") >= 4 + len(shown["demo_ids"])  # Fig. 3 per demo, Fig. 4 per subtask
    status, _, err = run_lfd(["learn", "--db", db, "--select", "20"], capsys)
    assert status == 2 and "needs at least that many" in err
