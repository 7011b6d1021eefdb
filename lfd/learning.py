"""Low-level learning (paper section 4.2): per subtask, the selected demos' end-effector
paths and their GMM, and the learned path by GMR.

For each subtask of the learned task (:mod:`lfd.task`) and each of its sub-paths a, b, c,
the demos' sub-paths form a group; :mod:`lfd.selection` resamples them to the group's
shortest length, compares them and selects ``n_selected``. The k-th selected sub-paths a,
b, c are joined into one path (eq. 3) whose time counts points: sub-path a spans time
0 to its length, b follows, then c, so that ``ee_on`` (suction On) is the length of a and
``ee_off`` (Off) that of a and b together, in every demo. Within a sub-path each RDP
point keeps its real time, scaled to the sub-path's span (ours: the paper does not say;
a rank would squeeze the pauses at grasp and release, where the path must be exact).
The quaternions of every demo are made continuous and put in one hemisphere with the
others (the start of the first demo's path decides) before the GMM over
``[t, x, y, z, qx, qy, qz, qw]`` is fitted (:mod:`lfd.gmm`); GMR at every time step gives
the learned path, its quaternions normalised.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np

from lfd.gmm import GaussianMixtureModel, GMMError, choose_n_components, fit_gmm
from lfd.selection import distance_matrix, normalise_group, resample_group, select
from lfd.task import Task, learn_task
from workcell.errors import UserError
from workcell.objects import SceneObject, mean_object, nearest_symmetric_yaw, rest_height, symmetric_yaw_difference
from workcell.poses import continuous_quaternions

__all__ = ["LearningParameters", "SubtaskModel", "LearnedModel", "LearningError", "learn_paths",
           "store_model", "load_model", "newest_model", "newest_or_learned_model", "model_to_record", "model_from_record", "aligned_phases", "SUB_PATHS"]

SUB_PATHS = ("a", "b", "c")


class LearningError(UserError):
    """Paths that cannot be learned with the given parameters; the message says what to change."""


@dataclass(frozen=True)
class LearningParameters:
    """What shapes the learned paths.

    Attributes
    ----------
    n_components : int or "bic"
        Gaussians per subtask (default 20: the GMR path keeps within about 10 mm RMS
        of the selected demos' mean, 15 gives 15-18 mm, 30 about 8 mm at four times
        the fitting time); "bic" chooses among
        ``bic_candidates`` by BIC (it tends to the largest).
    n_selected : int
        ``Ds``, demos kept per group (default 5: about half of nine demos).
    w1 : float
        Weight of the path distance in eq. (1); the important points get ``1 - w1``.
    random_state : int
    bic_candidates : tuple of int
    """

    n_components: int | Literal["bic"] = 20
    n_selected: int = 5
    w1: float = 0.5
    random_state: int = 0
    bic_candidates: tuple = (8, 12, 16, 20, 25, 30)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["bic_candidates"] = list(self.bic_candidates)
        return out

    @staticmethod
    def from_dict(data: dict) -> "LearningParameters":
        data = dict(data)
        data["bic_candidates"] = tuple(data.get("bic_candidates", ()))
        return LearningParameters(**data)


@dataclass
class SubtaskModel:
    """The learned model of one subtask.

    Attributes
    ----------
    key, arm : str
    selected : dict of sub-path -> list of int
        Demo ids selected per sub-path, the reference first.
    lengths : dict of sub-path -> int
        Points per RDP sub-path.
    ee_on, ee_off : int
        Time steps (point indices) where suction switches On and Off.
    gmm : GaussianMixtureModel
        Over ``[t, x, y, z, qx, qy, qz, qw]``.
    path : array, shape (n_steps, 8)
        The learned GMR path at t = 0, 1, ..., quaternions unit.
    durations : dict of sub-path -> float
        Mean duration of the selected demos' sub-paths, s (a nominal timing).
    holds : list of (t0, t1, component, blend)
        The stops at the grasp and the release (see :meth:`GaussianMixtureModel.regress`);
        their components are the pick and the place Gaussian.
    pick_object, place_object : SceneObject
        The original pick object at the grasp and place object at the release: their
        mean over the demos whose grasps (releases) make the pick (place) Gaussian.
    placement : tuple (x, y, z, yaw)
        The demonstrated placement: the part at rest in the place object's frame (m,
        rad), mean over those demos; what an executed placement is measured against.
    bic : dict of int -> float
        When the number of Gaussians was chosen by BIC.
    """

    key: str
    arm: str
    selected: dict
    lengths: dict
    ee_on: int
    ee_off: int
    gmm: GaussianMixtureModel
    path: np.ndarray
    durations: dict
    holds: list = field(default_factory=list)
    pick_object: SceneObject | None = None
    place_object: SceneObject | None = None
    placement: tuple = ()  # (x, y, z, yaw) of the placed part in the place object's frame
    bic: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict, repr=False)  # for the report; not stored

    @property
    def n_steps(self) -> int:
        return len(self.path)

    def to_dict(self) -> dict:
        assert self.pick_object is not None and self.place_object is not None, "a learned model has both"
        return {"key": self.key, "arm": self.arm, "selected": self.selected, "lengths": self.lengths,
                "ee_on": self.ee_on, "ee_off": self.ee_off, "gmm": self.gmm.to_dict(),
                "path": self.path.tolist(), "durations": self.durations,
                "holds": [list(h) for h in self.holds],
                "pick_object": self.pick_object.to_dict(), "place_object": self.place_object.to_dict(),
                "placement": list(self.placement),
                "bic": {str(k): v for k, v in self.bic.items()}}

    @staticmethod
    def from_dict(data: dict) -> "SubtaskModel":
        return SubtaskModel(key=data["key"], arm=data["arm"], selected=data["selected"],
                            lengths=data["lengths"], ee_on=int(data["ee_on"]), ee_off=int(data["ee_off"]),
                            gmm=GaussianMixtureModel.from_dict(data["gmm"]), path=np.array(data["path"]),
                            durations=data["durations"], holds=[tuple(h) for h in data.get("holds", [])],
                            pick_object=SceneObject.from_dict(data["pick_object"]),
                            place_object=SceneObject.from_dict(data["place_object"]),
                            placement=tuple(data["placement"]),
                            bic={int(k): v for k, v in data.get("bic", {}).items()})


@dataclass(kw_only=True)
class LearnedModel:
    """Everything learned: the task, the parameters, one model per subtask."""

    task: Task
    parameters: LearningParameters
    subtasks: dict  # key -> SubtaskModel, in the task's order
    demo_ids: list
    model_id: int | None = None  # once stored
    stale: str | None = None  # why it no longer stands for its demos (one deleted or disabled), else None

    def __getitem__(self, key: str) -> SubtaskModel:
        return self.subtasks[key]


def _subtask_paths(task: Task, key: str) -> dict:
    """demo id -> {sub-path: array (n_i, 8) of [t, x, y, z, q]}, one hemisphere."""
    out, reference = {}, None
    for segments in task.demos:
        label = next(lab for lab in segments.labels if lab.subtask.key == key)
        subtask = label.subtask
        demo_tcp = segments.tcp[subtask.arm]
        span = slice(subtask.start, subtask.stop + 1)
        pose = demo_tcp[span].copy()
        pose[:, 3:] = continuous_quaternions(pose[:, 3:])
        if reference is None:
            reference = pose[0, 3:]
        elif pose[0, 3:] @ reference < 0:
            pose[:, 3:] *= -1.0
        rows = np.c_[segments.times[span], pose]
        out[segments.demo_id] = {name: rows[subtask.sub_path(name).start - subtask.start:
                                             subtask.sub_path(name).stop - subtask.start]
                                 for name in SUB_PATHS}
    return out


_IMPORTANT = {"a": [-1], "b": [0, -1], "c": [0]}  # grasp at the end of a, ...
POINTS_PER_GAUSSIAN = 20  # the fewest path points a Gaussian may stand for
_IP_NAMES = {"a": [("grasp", -1)], "b": [("grasp", 0), ("release", -1)], "c": [("release", 0)]}
HOLD_RADIUS = 0.003  # m: the TCP within this of the grasp (release) point is holding there


def _landmarks(rows: np.ndarray, name: str) -> list[int]:
    """Sample indices of the landmarks inside one sub-path (ends excluded).

    a: where the final hold at the grasp begins; b: where the lift leaves the grasp and
    where the hold at the release begins; c: where the arm leaves the release. Holding
    means staying within ``HOLD_RADIUS`` of the grasp or release point.
    """
    position = rows[:, 1:4]

    def arrives(target):  # first sample after which the TCP stays near target
        far = np.flatnonzero(np.linalg.norm(position - target, axis=1) > HOLD_RADIUS)
        return int(far[-1]) + 1 if len(far) else 0

    def leaves(target):  # last sample before the TCP first moves away from target
        far = np.flatnonzero(np.linalg.norm(position - target, axis=1) > HOLD_RADIUS)
        return int(far[0]) - 1 if len(far) else len(rows) - 1

    n = len(rows) - 1
    first, last = position[0], position[-1]
    wanted = {"a": [(arrives, last)], "b": [(leaves, first), (arrives, last)], "c": [(leaves, first)]}[name]
    return [min(max(find(target), 0), n) for find, target in wanted]


def aligned_phases(group: list, name: str) -> tuple[list, np.ndarray]:
    """Phase in [0, 1] of every sample of a group's sub-paths, landmarks aligned.

    Each sub-path's time is mapped piecewise linearly so that its landmarks
    (:func:`_landmarks`) fall at the group's mean phases (landmark registration): the
    holds at the grasp and release span the same time in every demo, and so do the
    lifts and descents, which GMR would otherwise blend into dips and bumps.

    Parameters
    ----------
    group : list of array, shape (n_i, 8)
        ``[t, pose]`` rows of one sub-path in each demo.

    Returns
    -------
    phases : list of array, shape (n_i,)
    fractions : array
        The landmarks' phases, ends included (a: 3 values, b: 4, c: 3).
    """
    knots = []
    for rows in group:
        t = rows[:, 0]
        marks = [t[m] for m in _landmarks(rows, name)]
        knots.append(np.concatenate(([t[0]], np.maximum.accumulate(marks), [t[-1]])))
    fractions = np.mean([(k - k[0]) / (k[-1] - k[0]) for k in knots], axis=0)
    phases = [np.interp(rows[:, 0], np.maximum.accumulate(k) + 1e-9 * np.arange(len(k)), fractions)
              for rows, k in zip(group, knots)]
    return phases, fractions


def _holds(gmm: GaussianMixtureModel, breaks: list, lengths: dict, anchors: list) -> list:
    """The stops at the grasp and the release as GMR holds: (t0, t1, component, blend).

    The pick (place) Gaussian is the one with the highest responsibility at ``ee_on``
    (``ee_off``). Its spatial mean is set to the mean demonstrated grasp (release) pose
    ``anchors``, its covariance of pose with time to zero (the TCP holds still), and its
    own regression is the path while the demos hold still there, so
    that the path passes through the grasp and release the demos show (ours: plain GMR
    blends in the neighbours' lines, which cut these corners by millimetres, and EM
    weighs the demos of sub-paths a and b by how long each held still).
    """
    ee_on, ee_off = lengths["a"], lengths["a"] + lengths["b"]
    weights = gmm.responsibilities([ee_on, ee_off])
    holds = []
    for (t0, t1), row, pose in zip([(breaks[0], breaks[1]), (breaks[2], breaks[3])], weights, anchors):
        component = int(np.argmax(row))
        blend = float(np.sqrt(gmm.covariances[component, 0, 0]))
        holds.append((float(t0), float(t1), component, blend))
        gmm.means[component, 1:] = pose
        gmm.covariances[component, 0, 1:] = gmm.covariances[component, 1:, 0] = 0.0  # held still
    return holds


def _mean_pose(poses: dict) -> np.ndarray:
    """Mean of (x, y, z, q) rows by demo (each demo once), shape (7,); quaternion
    renormalised (the rows share a hemisphere)."""
    rows = np.array(list(poses.values()))
    mean = rows.mean(axis=0)
    mean[3:] /= np.linalg.norm(mean[3:])
    return mean


def _pose_scale(data: np.ndarray) -> np.ndarray:
    """EM's scale for ``[t, x, y, z, q]``: time by its spread, the three positions by one
    scale (the largest spread), the four quaternion components by one."""
    spread = data.std(axis=0)
    return np.r_[spread[0], np.full(3, spread[1:4].max()), np.full(4, max(spread[4:].max(), 1e-3))]


def _join(rows: dict, lengths: dict) -> np.ndarray:
    """Eq. (3): sub-paths a, b, c (phase-timed rows) as one path timed in points, (n, 8)."""
    pieces, offset = [], 0
    for name in SUB_PATHS:
        pieces.append(np.c_[offset + rows[name][:, 0] * lengths[name], rows[name][:, 1:]])
        offset += lengths[name]
    return np.vstack(pieces)


def _select_sub_paths(paths: dict, parameters: LearningParameters, key: str) -> tuple:
    """Per sub-path (a, b, c): the demos' landmark-aligned RDP paths compared and selected.

    Returns (selected: sub-path -> demo ids, lengths: sub-path -> points, durations,
    fractions: the landmarks' phases, resampled: demo -> sub-path -> rows, important:
    grasp/release -> demo -> pose of the selected demos there)."""
    demo_ids = list(paths)
    selected, lengths, durations, fractions = {}, {}, {}, {}
    resampled: dict[int, dict[str, np.ndarray]] = {d: {} for d in demo_ids}  # demo -> sub-path -> RDP rows (phase-timed)
    important: dict[str, dict[int, np.ndarray]] = {"grasp": {}, "release": {}}  # -> demo -> pose
    for name in SUB_PATHS:
        group = [paths[d][name] for d in demo_ids]
        phases, fractions[name] = aligned_phases(group, name)
        group = [np.column_stack((phase, rows[:, 1:])) for phase, rows in zip(phases, group)]
        n_points = min(len(p) for p in group)
        if n_points < 2:
            raise LearningError(f"{key}: sub-path {name} of a demo has fewer than two samples")
        normalised = normalise_group(group)
        keep = resample_group(normalised, n_points)
        distances = distance_matrix(np.array([p[k] for p, k in zip(normalised, keep)]),
                                    _IMPORTANT[name], parameters.w1)
        selected[name] = [demo_ids[i] for i in select(distances, parameters.n_selected)]
        durations[name] = float(np.mean([paths[d][name][-1, 0] - paths[d][name][0, 0] for d in selected[name]]))
        lengths[name] = n_points
        for i, demo_id in enumerate(demo_ids):
            resampled[demo_id][name] = group[i][keep[i]]
        for demo_id in selected[name]:  # the important points of every selected sub-path
            for where, point in _IP_NAMES[name]:
                important[where].setdefault(demo_id, paths[demo_id][name][point, 1:])
    return selected, lengths, durations, fractions, resampled, important


def _fit(data: np.ndarray, breaks: list, n_steps: int, parameters: LearningParameters, key: str) -> tuple:
    """(GMM, BIC scores) of the training data; the number of Gaussians checked against
    the points the path has, or chosen by BIC."""
    bic: dict[int, float] = {}  # by number of Gaussians, when chosen by BIC
    n_components = parameters.n_components
    if n_components != "bic" and n_components > n_steps // POINTS_PER_GAUSSIAN:
        raise LearningError(f"{key}: {n_components} Gaussians for a path of {n_steps} points: at most "
                            f"{n_steps // POINTS_PER_GAUSSIAN} ({POINTS_PER_GAUSSIAN} points each); use fewer "
                            f"or choose by BIC")
    scale = _pose_scale(data)
    try:
        if n_components == "bic":
            n_components, bic = choose_n_components(data, parameters.bic_candidates, parameters.random_state,
                                                    scale, breaks)
        return fit_gmm(data, int(n_components), random_state=parameters.random_state, scale=scale, breaks=breaks), bic
    except GMMError as err:
        raise LearningError(f"{key}: {err}") from err


def _learn_subtask(task: Task, key: str, parameters: LearningParameters) -> SubtaskModel:
    paths = _subtask_paths(task, key)
    selected, lengths, durations, fractions, resampled, important = _select_sub_paths(paths, parameters, key)
    # The k-th selected sub-paths a, b, c make the k-th training path (eq. 3).
    training = [_join({name: resampled[selected[name][k]][name] for name in SUB_PATHS}, lengths)
                for k in range(parameters.n_selected)]
    # The stops at the grasp and at the release each start a Gaussian of their own.
    la, lb = lengths["a"], lengths["b"]
    breaks = [fractions["a"][1] * la, la + fractions["b"][1] * lb,
              la + fractions["b"][2] * lb, la + lb + fractions["c"][1] * lengths["c"]]
    gmm, bic = _fit(np.vstack(training), breaks, sum(lengths.values()) + 1, parameters, key)
    holds = _holds(gmm, breaks, lengths, [_mean_pose(important["grasp"]), _mean_pose(important["release"])])
    steps = np.arange(sum(lengths.values()) + 1, dtype=float)
    out = gmm.regress(steps, holds=holds)
    out[:, 3:] /= np.linalg.norm(out[:, 3:], axis=1, keepdims=True)
    diagnostics = {"demos": dict(paths), "resampled": {d: _join(resampled[d], lengths) for d in paths},
                   "training": training}
    labels = {d.demo_id: next(lab for lab in d.labels if lab.subtask.key == key) for d in task.demos}
    return SubtaskModel(key=key, arm=task.subtask(key).arm, selected=selected, lengths=lengths,
                        ee_on=la, ee_off=la + lb, gmm=gmm, path=np.c_[steps, out],
                        durations=durations, holds=holds,
                        pick_object=mean_object([labels[d].pick_object for d in important["grasp"]]),
                        place_object=mean_object([labels[d].place_object for d in important["release"]]),
                        placement=_demonstrated_placement([labels[d] for d in important["release"]],
                                                          task.subtask(key).relation),
                        bic=bic, diagnostics=diagnostics)


def _demonstrated_placement(labels: list, relation: str) -> tuple:
    """Mean pose (x, y, z, yaw) of the released part at rest in the place object's frame.

    The frame is the first demo's place object frame, and every demo's place object is
    taken in its symmetric frame nearest that one (a plate long along y lies at the wrap
    of the canonical yaw, +-90 degrees: averaged as recorded, a part beside its +x end
    and the same part beside its -x end would mean a part in its middle).
    """
    rows = []
    reference_yaw = labels[0].place_object.yaw
    for label in labels:
        place, part = label.place_object, label.placed
        place_yaw = nearest_symmetric_yaw(place.yaw, reference_yaw, place.size, place.yaw_symmetry)
        c, s = np.cos(place_yaw), np.sin(place_yaw)
        d = np.asarray(part.position) - np.asarray(place.position)
        z = rest_height(relation, place.size, part.size)
        turn = symmetric_yaw_difference(part.yaw, place_yaw, part.size, part.yaw_symmetry)
        rows.append([c * d[0] + s * d[1], -s * d[0] + c * d[1], z, turn])
    reference = rows[0][3]
    for row in rows:  # one branch of the part's symmetry
        row[3] = reference + symmetric_yaw_difference(row[3], reference, labels[0].placed.size,
                                                      labels[0].placed.yaw_symmetry)
    return tuple(float(v) for v in np.mean(rows, axis=0))


def learn_paths(task: Task, parameters: LearningParameters | None = None, progress=None) -> LearnedModel:
    """Select similar demos and learn the GMM and GMR path of every subtask;
    ``progress(label, done, total)`` after each subtask.

    Each :class:`SubtaskModel` also carries ``diagnostics`` (not stored): per demo its
    sub-paths, its RDP path, and the training paths, for the learning report.

    Raises
    ------
    LearningError
        Fewer agreeing demos than ``n_selected``, or a number of Gaussians the data
        cannot support.
    """
    parameters = parameters or LearningParameters()
    if parameters.n_selected < 1:
        raise LearningError(f"--select {parameters.n_selected}: select at least one demo")
    if len(task.demos) < parameters.n_selected:
        left_out = f" ({len(task.disagreeing)} left out: see `lfd task show`)" if task.disagreeing else ""
        raise LearningError(
            f"{len(task.demos)} demos agree on the task{left_out}; selecting {parameters.n_selected} "
            f"needs at least that many: record more demos or lower --select")
    if parameters.n_components != "bic" and not (isinstance(parameters.n_components, int)
                                                 and parameters.n_components >= 5):
        raise LearningError(f"--gaussians {parameters.n_components}: give 'bic' or a number of at least 5 "
                            f"(one for each stop at the grasp and release and the moves between)")
    models = {}
    for k, subtask in enumerate(task.subtasks):
        models[subtask.key] = _learn_subtask(task, subtask.key, parameters)
        if progress is not None:
            progress(f"learned {subtask.key}", k + 1, len(task.subtasks))
    return LearnedModel(task=task, parameters=parameters, subtasks=models,
                        demo_ids=[d.demo_id for d in task.demos])


def store_model(database, model: LearnedModel) -> int:
    """Store ``model`` in the robot database with the parameters that made it."""
    record = model_to_record(model)
    return database.add_model(record["demo_ids"], record["parameters"], record["task"], record["subtasks"])


def newest_model(database) -> LearnedModel | None:
    """The newest model in the database (its task without the per-demo segmentation), or None.

    The model is returned stale or not; ``model.stale`` says why it is (a demo it was
    learned from was deleted or disabled): use such a model only to show it.
    """
    record = database.latest_model()
    if record is None:
        return None
    try:
        return model_from_record(record)
    except (KeyError, TypeError) as err:
        raise LearningError(f"{database.path}: model {record['id']} lacks {err} (stored by an older lfd); "
                            f"run `lfd learn --db {database.path}` again") from err


def newest_or_learned_model(database, say=None) -> LearnedModel:
    """The newest stored model or, when there is none or it is stale, one learned now
    from every enabled demo with the default parameters and stored (``say`` is told so)."""
    model = newest_model(database)
    if model is None or model.stale is not None:
        if say is not None:
            why = "no learned model" if model is None else f"model {model.model_id} is stale ({model.stale})"
            say(f"{database.path}: {why}: learning one with the defaults now")
        model = learn_paths(learn_task({d.id: database.demo(d.id) for d in database.demos()}))
        model.model_id = store_model(database, model)
    return model


def load_model(database) -> LearnedModel:
    """The newest model in the database; LearningError when there is none."""
    model = newest_model(database)
    if model is None:
        raise LearningError(f"{database.path}: no learned model; run `lfd learn --db {database.path}`")
    return model


def model_to_record(model: LearnedModel) -> dict:
    """The model as JSON-able records (what the database stores; what worker processes get)."""
    return {"id": model.model_id, "demo_ids": list(model.demo_ids), "parameters": model.parameters.to_dict(),
            "task": model.task.to_dict(), "subtasks": [m.to_dict() for m in model.subtasks.values()]}


def model_from_record(record: dict) -> LearnedModel:
    """The inverse of :func:`model_to_record` (and of a database row)."""
    task = Task.from_dict(record["task"])
    subtasks = {m["key"]: SubtaskModel.from_dict(m) for m in record["subtasks"]}
    return LearnedModel(task=task, parameters=LearningParameters.from_dict(record["parameters"]),
                        subtasks=subtasks, demo_ids=record["demo_ids"], model_id=record["id"],
                        stale=record.get("stale"))
