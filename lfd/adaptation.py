"""Online adaptation (paper section 5.1): the learned Gaussians' means moved to the current
objects and lifted over obstacles, then GMR with the modified means (eq. 6).

The steps follow the reconstruction in docs/adaptation.md:

1. The first and the last Gaussian (in time) keep their means: the arm at rest.
2. The pick and place Gaussians are the learned model's hold Gaussians (highest
   responsibility at ``ee_on`` and ``ee_off``).
3. Their means are carried from the original to the current object (findRot): with
   ``dyaw`` the smallest turn the part's symmetry allows, ``xy' = obj'.xy + Rz(dyaw)
   (xy - obj.xy)``, ``q' = q_rot(dyaw) q``; z follows the object's height change (ours;
   the paper keeps z, which is the same for an object on the table). The place mean is
   then moved in x, y and yaw so that the part, held as the pick mean grasps it, lands
   at the demonstrated placement (ours; see ``_release_for_placement``).
4. Close Gaussians (findCloseGaus): means within ``close_threshold`` (per x, y, z) of the
   pick or place mean; grouped before/after pick and before/after place by time.
5. They move with their pick or place Gaussian by the same shift, orientation turned by
   the same ``q_rot`` (modCloseGM).
6. The rest (modMidGM): the shift and turn are blended in proportion to time between the
   neighbouring anchors (first: none, pick group, place group, last: none; ours).
7. Gaussians in obstacles (findObsGM): a mean inside an obstacle's box grown by the
   safety distance, and between pick and place also by the held part (its footprint
   sideways, its height below the TCP).
8. Lift: such a mean rises by the obstacle's height (plus, carrying, the held part's
   height and the safety distance), and at least to clear the obstacle's top.

Then GMR gives the adapted path. Because Gaussians are lifted only where their means
are, the path between two of them can still cut an obstacle's corner: the path is
checked (the gripper and the held part as boxes against every obstacle) and the
Gaussians responsible where it comes closer than the safety distance are lifted again,
until it clears (ours). When the paper's assumptions fail the adaptation stops with
the reason: a part missing, an obstacle on a target, a turn beyond the wrist, a lift out
of reach, an obstacle it cannot clear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from lfd.clearance import UprightBox, box_distances, carried_boxes, cylinder_distances, points_to_rectangle
from lfd.learning import SubtaskModel
from workcell.errors import UserError
from workcell.grippers import SUCTION_CUP
from workcell.objects import SceneObject, symmetric_yaw_difference, upright_pose
from workcell.poses import tcp_yaw, turned_about_z

__all__ = ["AdaptationParameters", "AdaptedSubtask", "AdaptationError", "AdaptationKind", "adapt_subtask",
           "path_clearance", "LIFT_RULES"]

# How far a Gaussian inside an obstacle rises: "clearance" (ours) just over the obstacle's
# top by the safety distance; "paper" by the obstacle's full height (its rule).
LIFT_RULES = ("clearance", "paper")

# The assumption an AdaptationError says the scene breaks; a refusal's kind carries these words.
AdaptationKind = Literal["adaptation", "parameters", "part missing", "turned too far", "obstacle on a target",
                         "obstacle in the way", "out of reach"]


class AdaptationError(UserError):
    """The scene breaks an assumption of the adaptation; the message says which and why.

    ``kind`` names the assumption in a few words: ``part missing``, ``turned too far``,
    ``obstacle on a target``, ``obstacle in the way``, ``out of reach``.
    """

    def __init__(self, message: str, kind: AdaptationKind = "adaptation"):
        super().__init__(message)
        self.kind: AdaptationKind = kind


@dataclass(frozen=True)
class AdaptationParameters:
    """Thresholds of the adaptation, with their defaults.

    Attributes
    ----------
    close_threshold : tuple of 3 floats
        m, per x, y, z: a mean this close to the pick/place mean moves with it (default
        6 cm sideways, 25 cm up: the approach and lift from above).
    safety_distance : float
        m, what the gripper and the held part keep from obstacles (default 2 cm); an
        obstacle closer than this to a pick object or to where a part goes is "on a target".
    max_turn_deg : float
        The largest turn of a part the wrist may follow (default 120).
    reach : float
        m, the farthest TCP from the arm's shoulder (UR10: 1.3 m; default 1.2).
    inner_radius : float
        m, how near the TCP may come to the vertical axis through the arm's shoulder
        (default 0.42; ours): nearer, the elbow folds the forearm onto the shoulder link
        (a self-collision verification refuses). The path is pushed out to it, except
        on the straight approaches.
    max_iterations : int
        Lifting rounds for the path's clearance.
    straight_height, straight_blend : float
        m: the last (first) ``straight_height`` of the path towards (away from) a grasp or
        a release go straight down (up) over it, blended in over ``straight_blend`` above
        (ours, not the paper's: GMR's descent drifts sideways by millimetres, and a part
        placed 4 mm beside the base part would graze its edge on the way down).
    lift : str
        The lift rule (:data:`LIFT_RULES`): ``clearance`` (default) raises a Gaussian in an
        obstacle just over its top by the safety distance; ``paper`` by the obstacle's
        height (plus, carrying, the held part's and the safety distance).
    part_margin : float
        m, what the gripper and the held part keep from the other parts (waiting on the
        table or placed by earlier subtasks) outside the straight approach to a grasp or a
        release, where parts stand closer than the safety distance by design (default 5 mm).
    gripper_envelope : tuple of 3 floats
        m, the gripper as a box (l, w, h) above the TCP
        (:attr:`workcell.grippers.Gripper.envelope`; the round cup's by default).
    gripper_round : bool
        The gripper's body is the upright cylinder of diameter ``l`` in that box
        (:attr:`workcell.grippers.Gripper.round_body`): its clearance is the cylinder's.
    """

    close_threshold: tuple = (0.06, 0.06, 0.25)
    safety_distance: float = 0.02
    max_turn_deg: float = 120.0
    reach: float = 1.2
    inner_radius: float = 0.42
    max_iterations: int = 20
    straight_height: float = 0.04
    straight_blend: float = 0.02
    lift: str = "clearance"
    part_margin: float = 0.005
    gripper_envelope: tuple = SUCTION_CUP.envelope
    gripper_round: bool = SUCTION_CUP.round_body

    def __post_init__(self):
        if self.lift not in LIFT_RULES:
            raise AdaptationError(f"lift rule {self.lift!r}: use one of {', '.join(LIFT_RULES)}", kind="parameters")


@dataclass(kw_only=True)
class AdaptedSubtask:
    """The adapted model of one subtask.

    Attributes
    ----------
    means : array, shape (n_components, 8)
        The modified means.
    path : array, shape (n_steps, 8)
        GMR with the modified means, quaternions unit.
    grasp, release : array, shape (7,)
        The current grasp and release poses the path must reach at ``ee_on``/``ee_off``.
    moved : dict
        Component indices: ``pick``, ``place``, ``close_before_pick``, ... , ``blended``.
    lifted : dict of int -> float
        Lifted components and by how much (m).
    clearance : float
        The smallest distance of gripper and held part to an obstacle along the path (m;
        inf without obstacles).
    placed : SceneObject
        Where the part will stand after the release: the place object of a later subtask
        that puts a part on or beside this one.
    set_down : tuple of 4 floats, or empty
        The first motion of a regrasp (:mod:`lfd.regrasp`): the placement (x, y, z, yaw)
        in the place object's frame at which the part is set down on the table, to be
        picked up again; empty for a subtask's own motion.
    """

    key: str
    arm: str
    means: np.ndarray
    path: np.ndarray
    ee_on: int
    ee_off: int
    grasp: np.ndarray
    release: np.ndarray
    moved: dict
    lifted: dict = field(default_factory=dict)
    clearance: float = math.inf
    original_path: np.ndarray | None = None
    placed: SceneObject | None = None
    set_down: tuple = ()

    def errors(self) -> dict:
        """Grasp and release errors of the path: mm and degrees."""
        out = {}
        for name, index, target in (("grasp", self.ee_on, self.grasp), ("release", self.ee_off, self.release)):
            at = self.path[index, 1:]
            out[f"{name}_error_mm"] = 1000 * float(np.linalg.norm(at[:3] - target[:3]))
            dot = min(1.0, abs(float(at[3:] @ target[3:])))
            out[f"{name}_error_deg"] = math.degrees(2 * math.acos(dot))
        return out


def _carry(mean: np.ndarray, original, current, turn: float) -> np.ndarray:
    """Step 3: a mean at ``original`` carried rigidly (about z) to ``current``."""
    c, s = math.cos(turn), math.sin(turn)
    offset = mean[1:3] - np.asarray(original.position[:2])
    out = turned_about_z(mean, turn)
    out[1:3] = np.asarray(current.position[:2]) + [c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]]
    out[3] = mean[3] + (current.position[2] - original.position[2])
    return out


def _release_for_placement(grasp: np.ndarray, release: np.ndarray, *, pick_now, place_now, place_yaw: float,
                           placement) -> tuple:
    """The place mean moved so that the part, held as it is grasped now, lands where the
    demos placed it relative to the place object (ours).

    The pick and place Gaussians are means over different demos (those selected for
    sub-paths a and b, and for b and c), so the carried release alone can turn the part
    by a teacher's spread (2 degrees measured). Here the grasp of now (the TCP in the part's
    frame) is composed with the demonstrated placement for x, y and the turn about z; the
    height stays the carried release's (the demos let go a little above the support).

    ``place_yaw`` is the place object's yaw in the symmetric frame the placement was
    learned in (the demos' place object turned by the smallest turn to it now).

    Returns the new mean (8,) and the extra turn about z (rad).
    """
    tcp_yaw_grasp = float(tcp_yaw(grasp[None, 1:])[0])
    offset_yaw = tcp_yaw_grasp - float(pick_now.yaw)  # how the cup sits on the part
    c, s = math.cos(pick_now.yaw), math.sin(pick_now.yaw)
    d = grasp[1:3] - np.asarray(pick_now.position[:2])
    in_part = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])  # the cup in the part's frame
    x, y, _, yaw = placement
    cp, sp = math.cos(place_yaw), math.sin(place_yaw)
    part_xy = np.asarray(place_now.position[:2]) + [cp * x - sp * y, sp * x + cp * y]
    part_yaw = float(place_yaw) + yaw
    # The demonstrated yaw is known up to the part's symmetry: take the branch nearest the
    # carried release, so that the wrist turns the least.
    carried_part_yaw = float(tcp_yaw(release[None, 1:])[0]) - offset_yaw
    part_yaw = carried_part_yaw + symmetric_yaw_difference(part_yaw, carried_part_yaw, pick_now.size,
                                                            pick_now.yaw_symmetry)
    cy, sy = math.cos(part_yaw), math.sin(part_yaw)
    extra = part_yaw - carried_part_yaw
    out = turned_about_z(release, extra)
    out[1:3] = part_xy + [cy * in_part[0] - sy * in_part[1], sy * in_part[0] + cy * in_part[1]]
    return out, extra


def _rotated(xy: np.ndarray, yaw: float) -> np.ndarray:
    """``xy`` (2,) turned by ``yaw`` about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])


def _turn(original, current, parameters: AdaptationParameters, what: str) -> float:
    turn = symmetric_yaw_difference(current.yaw, original.yaw, original.size, original.yaw_symmetry)
    if abs(math.degrees(turn)) > parameters.max_turn_deg:
        raise AdaptationError(f"{what} is turned {math.degrees(turn):.0f} deg from the demos; the wrist "
                              f"follows at most {parameters.max_turn_deg:.0f} deg: turn it back",
                              kind="turned too far")
    return turn


def path_clearance(path: np.ndarray, ee_on: int, ee_off: int, *, held_size, obstacles: list,
                   held_yaw_offset: float = 0.0, envelope=SUCTION_CUP.envelope,
                   round_body: bool = SUCTION_CUP.round_body) -> np.ndarray:
    """Smallest distance per step of the gripper (its ``envelope``, a box (l, w, h) above
    the TCP, or with ``round_body`` the upright cylinder of diameter l in it) and, between
    ``ee_on`` and ``ee_off``, the held part to any obstacle, shape (n_steps,); inf without
    obstacles."""
    n = len(path)
    clearance = np.full(n, np.inf)
    if not obstacles:
        return clearance
    carrying = np.zeros(n, dtype=bool)
    carrying[ee_on: ee_off] = True
    gripper, part = carried_boxes(path[:, 1:], held_size, carrying, held_yaw_offset, envelope=envelope)
    for obstacle in obstacles:
        box = UprightBox.of(obstacle)
        if round_body:
            reach = cylinder_distances(gripper.centres, float(envelope[0]) / 2, float(envelope[2]), box)
        else:
            reach = box_distances(gripper, box)
        clearance = np.minimum(clearance, reach)
        if carrying.any():
            clearance[carrying] = np.minimum(clearance[carrying], box_distances(part, box))
    return clearance


def _check_reach(subtask, arm: str, *, pick, released, shoulder, parameters: AdaptationParameters) -> None:
    """A part, or where it goes, farther from the arm's shoulder than the arm reaches: stop."""
    for what, target in ((subtask.pick, pick), (f"where {subtask.pick} goes", released)):
        top = np.asarray(target.position, dtype=float) + [0.0, 0.0, target.size[2] / 2]
        distance = float(np.linalg.norm(top - np.asarray(shoulder)))
        if distance > parameters.reach:
            raise AdaptationError(
                f"{subtask.key}: {what} (x {top[0]:.3f}, y {top[1]:.3f}) is {distance:.2f} m from the {arm} arm's "
                f"shoulder; it reaches {parameters.reach:.2f} m: out of reach; move {subtask.pick} towards the "
                f"{arm} arm", kind="out of reach")


def _check_targets(subtask, pick, released, obstacles, parameters):
    """An obstacle on or crowding the pick object or where the part goes: stop."""
    for obstacle in obstacles:
        grown = UprightBox.of(obstacle)
        for what, target in (("the pick object " + subtask.pick, pick),
                             (f"where {subtask.pick} goes", released)):
            gap = float(box_distances(UprightBox.of(target), grown)[0])
            if gap < parameters.safety_distance:
                raise AdaptationError(
                    f"{subtask.key}: an obstacle ({obstacle.size[0] * 100:.0f} x {obstacle.size[1] * 100:.0f} x "
                    f"{obstacle.size[2] * 100:.0f} cm at x {obstacle.position[0]:.3f}, y {obstacle.position[1]:.3f}) "
                    f"is {1000 * gap:.0f} mm from {what}, less than the safety distance "
                    f"{1000 * parameters.safety_distance:.0f} mm: an obstacle on a target; clear it away",
                    kind="obstacle on a target")


def adapt_subtask(model: SubtaskModel, subtask, current: dict, *, obstacles: list,
                  parameters: AdaptationParameters | None = None, shoulder=None,
                  steps: np.ndarray | None = None, parts_in_the_way: list | None = None) -> AdaptedSubtask:
    """Adapt one learned subtask to the current scene.

    Parameters
    ----------
    model : SubtaskModel
    subtask : lfd.task.TaskSubtask
        Its pick and place object names.
    current : dict of name -> object
        Current objects with ``position`` (3,), ``yaw``, ``size`` (identified parts).
    obstacles : list of objects
        The same, for the obstacles.
    shoulder : array, shape (3,), optional
        The arm's shoulder in the world, for the reach check.
    steps : array, optional
        Times to regress the path at (default: the learned path's, one per point).
    parts_in_the_way : list of objects, optional
        The other parts on the table (waiting, or placed by earlier subtasks): the path
        keeps ``parameters.part_margin`` from them outside its straight approaches.

    Raises
    ------
    AdaptationError
    """
    parameters = parameters or AdaptationParameters()
    for role, name in (("pick", subtask.pick), ("place", subtask.place)):
        if name not in current:
            raise AdaptationError(f"{subtask.key}: the {role} object {name} is not on the table (not identified); "
                                  f"put it back or choose an order without {subtask.key}", kind="part missing")
    pick_now, place_now = current[subtask.pick], current[subtask.place]
    turn_pick = _turn(model.pick_object, pick_now, parameters, f"{subtask.key}: {subtask.pick}")
    turn_place = _turn(model.place_object, place_now, parameters, f"{subtask.key}: {subtask.place}")
    modified, moved = _modified_means(model, pick_now=pick_now, place_now=place_now, turn_pick=turn_pick,
                                      turn_place=turn_place, parameters=parameters)
    k_pick, k_place = moved["pick"][0], moved["place"][0]
    held_size = np.asarray(pick_now.size, dtype=float)
    held_yaw_offset = float(tcp_yaw(modified[k_pick][None, 1:])[0] - pick_now.yaw)
    # Where the part will stand: held as it is grasped, at the adapted release.
    release = modified[k_place]
    part_yaw = float(tcp_yaw(release[None, 1:])[0]) - held_yaw_offset
    cup_in_part = _rotated(modified[k_pick, 1:3] - np.asarray(pick_now.position[:2]), -float(pick_now.yaw))
    centre = release[1:3] - _rotated(cup_in_part, part_yaw)
    released = SceneObject(subtask.pick, (centre[0], centre[1], release[3] - held_size[2] / 2), part_yaw,
                           tuple(held_size),
                           yaw_symmetry=pick_now.yaw_symmetry)
    _check_targets(subtask, pick_now, released, obstacles, parameters)
    if shoulder is not None:
        _check_reach(subtask, model.arm, pick=pick_now, released=released, shoulder=shoulder, parameters=parameters)
    grasp, release = modified[k_pick, 1:].copy(), modified[k_place, 1:].copy()
    lifted = _lift_out_of_obstacles(modified, model, held_size=held_size, obstacles=obstacles, parameters=parameters,
                                    targets=(k_pick, k_place))
    steps = model.path[:, 0] if steps is None else np.asarray(steps, dtype=float)
    ee_on, ee_off = (int(np.searchsorted(steps, t)) for t in (model.ee_on, model.ee_off))
    order = np.argsort(model.gmm.means[:, 0])
    fixed = (k_pick, k_place, int(order[0]), int(order[-1]))
    path, clearance = _clear_path(model, modified, steps=steps, targets=(ee_on, ee_off), held_size=held_size,
                                  held_yaw_offset=held_yaw_offset, obstacles=obstacles,
                                  parts=list(parts_in_the_way or ()), lifted=lifted, fixed=fixed, parameters=parameters,
                                  key=subtask.key, shoulder=shoulder)
    if shoulder is not None:
        distance = np.linalg.norm(path[:, 1:4] - np.asarray(shoulder), axis=1)
        if distance.max() > parameters.reach:
            step = int(np.argmax(distance))
            raise AdaptationError(f"{subtask.key}: the adapted path leaves the arm's reach ({distance[step]:.2f} m "
                                  f"from the shoulder at step {step}, at most {parameters.reach:.2f} m): "
                                  f"the lift over an obstacle is too high; move the obstacle", kind="out of reach")
    return AdaptedSubtask(key=model.key, arm=model.arm, means=modified, path=path, ee_on=ee_on,
                          ee_off=ee_off, grasp=grasp, release=release, moved=moved, lifted=lifted,
                          clearance=float(clearance.min()), original_path=model.path, placed=released)


def _modified_means(model: SubtaskModel, *, pick_now, place_now, turn_pick: float, turn_place: float,
                    parameters: AdaptationParameters) -> tuple:
    """Steps 1-6: the means (n_components, 8) carried to the current objects, and which
    components moved how (``pick``, ``place``, ``close_before_pick``, ..., ``blended``)."""
    means = model.gmm.means.copy()
    order = np.argsort(means[:, 0])
    first, last = int(order[0]), int(order[-1])
    k_pick, k_place = int(model.holds[0][2]), int(model.holds[1][2])
    new = {k_pick: _carry(means[k_pick], model.pick_object, pick_now, turn_pick),
           k_place: _carry(means[k_place], model.place_object, place_now, turn_place)}
    if model.placement:
        assert model.place_object is not None, "a learned model has its objects"
        new[k_place], extra = _release_for_placement(new[k_pick], new[k_place], pick_now=pick_now, place_now=place_now,
                                                     place_yaw=model.place_object.yaw + turn_place,
                                                     placement=model.placement)
        turn_place += extra
    shift = {k_pick: new[k_pick][1:4] - means[k_pick, 1:4], k_place: new[k_place][1:4] - means[k_place, 1:4]}
    turn = {k_pick: turn_pick, k_place: turn_place}
    moved = {"pick": [k_pick], "place": [k_place], "close_before_pick": [], "close_after_pick": [],
             "close_before_place": [], "close_after_place": [], "blended": []}
    _move_close(means, new, shift=shift, turn=turn, moved=moved, ends=(first, last), parameters=parameters)
    # Step 6: the rest blended in time between anchors (first and last: unmoved).
    shift[first] = shift[last] = np.zeros(3)
    turn[first] = turn[last] = 0.0
    new[first], new[last] = means[first].copy(), means[last].copy()
    anchors = sorted(shift, key=lambda k: means[k, 0])
    anchor_times = np.array([means[k, 0] for k in anchors])
    for k in range(len(means)):
        if k in new:
            continue
        i = int(np.clip(np.searchsorted(anchor_times, means[k, 0]), 1, len(anchors) - 1))
        a, b = anchors[i - 1], anchors[i]
        w = (means[k, 0] - means[a, 0]) / max(means[b, 0] - means[a, 0], 1e-9)
        new[k] = turned_about_z(means[k], (1 - w) * turn[a] + w * turn[b])
        new[k][1:4] = means[k, 1:4] + (1 - w) * shift[a] + w * shift[b]
        moved["blended"].append(k)
    return np.array([new[k] for k in range(len(means))]), moved


def _move_close(means, new: dict, *, shift: dict, turn: dict, moved: dict, ends: tuple,
                parameters: AdaptationParameters) -> None:
    """Steps 4-5: Gaussians close to the pick or place Gaussian move with it (the same
    shift, the same turn about z); ``new``, ``shift``, ``turn`` and ``moved`` gain them."""
    k_pick, k_place = moved["pick"][0], moved["place"][0]
    threshold = np.asarray(parameters.close_threshold)
    for k in range(len(means)):
        if k in (*ends, k_pick, k_place):
            continue
        near = [a for a in (k_pick, k_place) if np.all(np.abs(means[k, 1:4] - means[a, 1:4]) <= threshold)]
        if not near:
            continue
        anchor = min(near, key=lambda a: abs(means[k, 0] - means[a, 0]))
        side = "before" if means[k, 0] < means[anchor, 0] else "after"
        moved[f"close_{side}_{'pick' if anchor == k_pick else 'place'}"].append(k)
        new[k] = turned_about_z(means[k], turn[anchor])
        new[k][1:4] = means[k, 1:4] + shift[anchor]
        shift[k], turn[k] = shift[anchor], turn[anchor]


def _lift_out_of_obstacles(modified: np.ndarray, model: SubtaskModel, *, held_size, obstacles: list,
                           parameters: AdaptationParameters, targets: tuple) -> dict:
    """Steps 7-8: a mean inside an obstacle's box (grown by the safety distance and, while
    carrying, by the held part) rises by the obstacle's height (plus, carrying, the held
    part's and the safety distance), at least to clear its top. Changes ``modified``;
    returns component -> lift (m)."""
    lifted: dict = {}
    for k in range(len(modified)):
        if k in targets:
            continue
        carrying = model.ee_on <= modified[k, 0] <= model.ee_off
        for obstacle in obstacles:
            grow = parameters.safety_distance + (0.5 * float(np.hypot(*held_size[:2])) if carrying else 0.0)
            local = upright_pose(obstacle).inverse() @ modified[k, 1:4]
            half = np.asarray(obstacle.size) / 2
            top = obstacle.position[2] + half[2]
            reach_below = held_size[2] if carrying else 0.0
            inside = np.all(np.abs(local[:2]) <= half[:2] + grow) and \
                local[2] - reach_below <= half[2] + parameters.safety_distance
            if inside:
                target_z = top + parameters.safety_distance + reach_below
                if parameters.lift == "paper":
                    lift = obstacle.size[2] + (held_size[2] + parameters.safety_distance if carrying else 0.0)
                    target_z = max(modified[k, 3] + lift, target_z)
                target_z = max(modified[k, 3], target_z)
                lifted[k] = lifted.get(k, 0.0) + target_z - modified[k, 3]
                modified[k, 3] = target_z
    return lifted


def _clear_path(model: SubtaskModel, modified: np.ndarray, *, steps, targets: tuple, held_size, held_yaw_offset: float,
                obstacles: list, parts: list, lifted: dict, fixed: tuple, parameters: AdaptationParameters,
                key: str, shoulder=None) -> tuple:
    """GMR with the modified means, straight at the targets, and, with ``shoulder`` (3,),
    pushed out of the inner cylinder about it; where the path still comes
    closer than the safety distance to an obstacle (than ``part_margin`` to another part,
    outside the straight approaches), the Gaussians responsible there (except ``fixed``)
    rise again, until it clears. Returns (path, clearance to the obstacles per step);
    changes ``modified`` and ``lifted``."""
    gmm, holds = model.gmm, model.holds
    ee_on, ee_off = targets
    carrying = None
    heights = None
    for round_ in range(parameters.max_iterations + 1):
        regressed = _regress(gmm, modified, steps, holds)
        if heights is None:
            heights = _straight_heights(regressed, targets, obstacles, parameters)
        path = _straight_at_targets(regressed, targets, parameters, heights=heights)
        if shoulder is not None:
            # Pushed sideways, the path may meet an obstacle (a tall tool at the
            # cylinder's edge): the clearance is checked after the push.
            path = _out_of_the_inner_cylinder(path, targets, np.asarray(shoulder), parameters, heights=heights)
        if carrying is None:
            carrying = (np.arange(len(path)) >= ee_on) & (np.arange(len(path)) < ee_off)
            approach = _approaches(path, targets, parameters, heights=heights)
        # On the straight approaches the path cannot move: there an obstacle must keep the
        # part margin (one closer than the safety distance to the target itself was refused
        # as an obstacle on a target; verification checks the exact geometry).
        margin = np.where(approach, parameters.part_margin, parameters.safety_distance)
        clearance, deficit = _shortfall(path, ee_on, ee_off, held_size=held_size, held_yaw_offset=held_yaw_offset,
                                        carrying=carrying, boxes=obstacles, margin=margin,
                                        envelope=parameters.gripper_envelope,
                                        round_body=parameters.gripper_round)
        _, part_deficit = _shortfall(path, ee_on, ee_off, held_size=held_size, held_yaw_offset=held_yaw_offset,
                                     carrying=carrying, boxes=parts, margin=parameters.part_margin,
                                     envelope=parameters.gripper_envelope,
                                     round_body=parameters.gripper_round)
        deficit = np.maximum(deficit, np.where(approach, 0.0, part_deficit))
        short = deficit > 0
        if not short.any() or round_ == parameters.max_iterations:
            break
        weights = gmm.responsibilities(path[short, 0], modified)
        # Each responsible Gaussian rises by the largest deficit it is responsible for.
        for k in range(len(modified)):
            if k in fixed:
                continue
            share = weights[:, k]
            if share.max() < 0.05:
                continue
            rise = float(np.max(deficit[short] * (share > 0.05))) + 0.005
            modified[k, 3] += rise
            lifted[k] = lifted.get(k, 0.0) + rise
    if short.any():
        step = int(np.argmax(deficit))
        what = ("an obstacle" if clearance[step] < margin[step] else "another part")
        raise AdaptationError(
            f"{key}: after {parameters.max_iterations} rounds of lifting, the path still comes "
            f"{1000 * deficit[step]:.0f} mm too close to {what} at step {step} (safety distance "
            f"{1000 * parameters.safety_distance:.0f} mm from obstacles, {1000 * parameters.part_margin:.0f} mm from "
            f"parts): it is too close to the targets to pass over; move it", kind="obstacle in the way")
    return path, clearance


def _out_of_the_inner_cylinder(path: np.ndarray, targets, shoulder: np.ndarray,
                               parameters: AdaptationParameters, *, heights: tuple | None = None) -> np.ndarray:
    """``path`` (n, 8) with every step nearer than ``inner_radius`` to the vertical axis
    through ``shoulder`` pushed out to it (sideways, height kept), but for the straight
    approaches to ``targets``."""
    offset = path[:, 1:3] - shoulder[:2]
    radius = np.linalg.norm(offset, axis=1)
    inside = (radius < parameters.inner_radius) & ~_approaches(path, targets, parameters, heights=heights)
    if not inside.any():
        return path
    path = path.copy()
    path[inside, 1:3] = shoulder[:2] + offset[inside] * (parameters.inner_radius / np.maximum(radius[inside], 1e-6))[:, None]
    return path


def _straight_heights(path: np.ndarray, targets, obstacles: list, parameters: AdaptationParameters) -> tuple:
    """m, per target step: how high above it the path comes straight down onto it (goes
    straight up from it): ``straight_height``, or, where a tool within the gripper's
    reach of the target rises higher than that, up to the part margin over the tool's top.
    Beside a tall tool the gripper cannot come in aslant without passing through it; it
    comes over the target above the tool (where the lift puts it) and down from there,
    keeping the part margin from the tool, as on any straight approach."""
    length, width, _ = parameters.gripper_envelope
    beside = (length / 2 if parameters.gripper_round else 0.5 * math.hypot(length, width)) + parameters.safety_distance
    heights = []
    for target in targets:
        xyz, height = path[target, 1:4], parameters.straight_height
        for obstacle in obstacles:
            gap = float(points_to_rectangle(xyz[None, None, :2], UprightBox.of(obstacle))[0, 0])
            rise = obstacle.position[2] + obstacle.size[2] / 2 + parameters.part_margin - xyz[2]
            if gap < beside and rise > height:
                height = rise
        heights.append(height)
    return tuple(heights)


def _zone_height(path: np.ndarray, target: int, direction: int, height: float,
                 parameters: AdaptationParameters) -> float:
    """m: the straight stretch's height on one side of ``target`` (``direction`` -1: the
    way down onto it, 1: the way up from it): ``height``, where the path rises that high
    (and the blend) above the target on that side, else ``straight_height``. A straight
    stretch that reached the path's end would pull the arm's rest pose over the target."""
    side = path[target::direction, 3]
    if height > parameters.straight_height and side.max() - path[target, 3] < height + parameters.straight_blend:
        return parameters.straight_height
    return height


def _approaches(path: np.ndarray, targets, parameters: AdaptationParameters, *,
                heights: tuple | None = None) -> np.ndarray:
    """Steps of the straight approaches: next to a target step and lower than its
    straight height (``heights``, one per target; ``straight_height`` by default) plus
    ``straight_blend`` above it, shape (n_steps,) bool."""
    inside = np.zeros(len(path), dtype=bool)
    heights = heights or (parameters.straight_height,) * len(targets)
    for target, height in zip(targets, heights):
        inside[target] = True
        for direction in (-1, 1):
            reach = _zone_height(path, target, direction, height, parameters) + parameters.straight_blend
            i = target + direction
            while 0 <= i < len(path) and path[i, 3] - path[target, 3] < reach:
                inside[i] = True
                i += direction
    return inside


def _shortfall(path, ee_on: int, ee_off: int, *, held_size, held_yaw_offset: float, carrying, boxes: list,
               margin, envelope, round_body: bool) -> tuple:
    """(clearance (n_steps,), deficit (n_steps,)): the distance of gripper and held part to
    ``boxes`` per step, and how much the path must rise where it is closer than
    ``margin`` (m, one or per step): by the shortfall, and at least over the top of the
    box it is too close to (the held part's height more while carrying)."""
    clearance, deficit = np.full(len(path), np.inf), np.zeros(len(path))
    reach_below = np.where(carrying, held_size[2], 0.0)
    for box in boxes:
        one = path_clearance(path, ee_on, ee_off, held_size=held_size, obstacles=[box], held_yaw_offset=held_yaw_offset,
                             envelope=envelope, round_body=round_body)
        close = one < margin
        over = box.position[2] + box.size[2] / 2 + margin + reach_below - path[:, 3]
        deficit = np.where(close, np.maximum(deficit, np.maximum(margin - one, over)), deficit)
        clearance = np.minimum(clearance, one)
    return clearance, deficit


def _straight_at_targets(path: np.ndarray, targets, parameters: AdaptationParameters, *,
                         heights: tuple | None = None) -> np.ndarray:
    """``path`` (n, 8) with its x, y pulled over each target step's where it is lower than
    its straight height (``heights``, one per target, :func:`_straight_heights`;
    ``straight_height`` by default) above it (fully) or up to ``straight_blend`` higher
    (smoothly)."""
    path = path.copy()
    heights = heights or (parameters.straight_height,) * len(targets)
    for target, target_height in zip(targets, heights):
        xy, z = path[target, 1:3].copy(), path[target, 3]
        for direction in (-1, 1):
            height = _zone_height(path, target, direction, target_height, parameters)
            reach = height + parameters.straight_blend
            i = target + direction
            while 0 <= i < len(path) and path[i, 3] - z < reach:
                u = np.clip((path[i, 3] - z - height) / parameters.straight_blend, 0.0, 1.0)
                w = u * u * (3 - 2 * u)  # 0 near the target, 1 above the blend
                path[i, 1:3] = w * path[i, 1:3] + (1 - w) * xy
                i += direction
    return path


def _regress(gmm, means, steps, holds) -> np.ndarray:
    out = gmm.regress(steps, means=means, holds=holds)
    out[:, 3:] /= np.linalg.norm(out[:, 3:], axis=1, keepdims=True)
    return np.c_[steps, out]
