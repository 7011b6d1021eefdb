"""The offline phase as the front ends need it: enough demos, and a model learned from them.

``lfd run`` and the station both start a session this way: demos are recorded on the
demonstration scene until the database holds as many as asked (an interrupted recording
keeps its whole demos and goes on from there), and the newest model learned from exactly
these demos is used, or a new one is learned (segmentation, labeling, selection of
similar demos, GMM/GMR) and stored, with its learning report.
"""

from __future__ import annotations

import os
from contextlib import nullcontext
from pathlib import Path

from lfd.learning import LearningParameters, learn_paths, newest_model, store_model
from lfd.learning_report import learning_report
from lfd.recording import next_indices, record_demos
from lfd.task import learn_task
from workcell import load_scenario

__all__ = ["ensure_demos", "ensure_model"]


def ensure_demos(db, wanted: int, *, scenario_path, seed: int, workers: int = 0, say=print, progress=None,
                 clock=None, cancel=None) -> dict:
    """The database's demos by id, after recording (``workers`` processes; 0: up to
    two) as many more as ``wanted`` asks; ``progress(done, total)`` after each. Once
    ``cancel`` (a :class:`threading.Event`) is set, the recording stops within a moment
    and raises :class:`lfd.recording.RecordingCancelled`; the demos finished are kept."""
    have = len(db.demos())
    if have < wanted:
        scenario = load_scenario(scenario_path)
        workers = workers or max(1, min(2, os.cpu_count() or 1))
        elapsed = clock.elapsed() + " " if clock is not None else ""
        say(f"{elapsed}{have} demos of {wanted}: the teachers demonstrate {wanted - have} more on "
            f"{scenario.source} ({workers} at a time)")
        done = [0]
        if progress is not None:
            progress(0, wanted - have)

        def stored(demo_id, demo):
            done[0] += 1
            if progress is not None:
                progress(done[0], wanted - have)

        with clock.stage("recording") if clock is not None else nullcontext():
            stored_seeds = [d.seed for d in db.demos(include_disabled=True) if d.seed is not None]
            record_demos(db, scenario, seed=seed, indices=next_indices(stored_seeds, seed, wanted - have),
                         workers=workers, on_stored=stored, cancel=cancel)
    return {d.id: db.demo(d.id) for d in db.demos()}


def ensure_model(db, demos: dict, *, seed: int, out, say=print, clock=None, progress=None, background=None):
    """The newest model learned from exactly ``demos``, or one learned now (EM seeded by
    ``seed``) and stored, its learning report written to ``out/learning.html`` (given a
    :class:`lfd.background.BackgroundWriter`, by its worker: the caller waits for it)."""
    elapsed = (lambda: clock.elapsed() + " ") if clock is not None else (lambda: "")
    model = newest_model(db)
    if model is not None and model.stale is None and sorted(model.demo_ids) == sorted(demos):
        say(f"{elapsed()}model {model.model_id} was learned from these {len(demos)} demos: using it")
        return model
    if model is not None:
        why = f"is stale ({model.stale})" if model.stale else "was learned from other demos"
        say(f"{elapsed()}model {model.model_id} {why}: learning anew")
    say(f"{elapsed()}learning from {len(demos)} demos: segmentation, labeling, selection, GMM/GMR ...")
    with clock.stage("learning") if clock is not None else nullcontext():
        task = learn_task(demos)
        model = learn_paths(task, LearningParameters(random_state=seed), progress)
        model.model_id = store_model(db, model)
    path = Path(out) / "learning.html"
    if background is None:
        written = f"wrote {learning_report(task, demos, path, model)}"
    else:
        background.submit(f"learning report {path}", learning_report, task, demos, path, model)
        written = f"writing {path} beside the run"
    say(f"{elapsed()}model {model.model_id}: {len(task.subtasks)} subtasks ({', '.join(task.order)}) from "
        f"{len(task.demos)} agreeing demos; {written}")
    for demo_id, reason in task.disagreeing.items():
        say(f"  left out demo {demo_id}: {reason}")
    return model
