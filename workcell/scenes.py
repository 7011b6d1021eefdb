"""Randomised scenes: the parts moved and turned, tools dropped on the table.

The online phase meets changed scenes: :func:`random_scene` makes them, seeded, from a
base scenario, for tests, evaluation and benchmarks; :func:`shape_scene` those of the
mesh-parts product (a cylinder and an L-bracket beside a box), turned any amount.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, replace

import numpy as np

from models import MODELS_DIR
from workcell.assembly import pose_from_xyz_yaw
from workcell.objects import (
    SceneObject,
    canonical_box,
    footprint_corners,
    part_yaw_symmetry,
    symmetric_yaw_difference,
    symmetry_period,
)
from workcell.obstacle_shapes import BoxShape
from workcell.scenario import (
    ObjectPose,
    Obstacle,
    Scenario,
    ScenarioError,
    check_placement,
    load_scenario,
)

__all__ = ["random_scene", "obstacle_size", "shape_scene", "start_objects", "goal_footprints", "base_twin_turns",
           "built_end_turn", "Difficulty", "wrist_room_gap", "WRIST_ROOM",
           "DIFFICULTIES", "SHAPES_SCENARIO"]

# The product whose parts are a box, a cylinder and an L-bracket (see its catalogue).
SHAPES_SCENARIO = MODELS_DIR / "scenarios" / "mesh_parts.yaml"

# Tools a person may leave on the table: sizes (m) that are no part of the assembly.
_MIN_DIFFERENCE = 0.015  # an obstacle differs from every part by this much in some size
_OBJECT_GAP = 0.02  # m: objects on the table keep this far apart


@dataclass(frozen=True)
class Difficulty:
    """How far a randomised scene departs from the demonstrations' (``lfd evaluate
    --difficulty``).

    Attributes
    ----------
    name : str
    max_shift : float
        m, the farthest a part moves from where the demos found it.
    max_turn_deg : float
        The largest turn of a part (180: any).
    obstacles : tuple of 2 ints
        The fewest and most obstacles (tools) on the table.
    obstacle_height : tuple of 2 floats
        m, the range of the obstacles' heights.
    obstacle_clearance : float
        m, the least distance of an obstacle from a part and from where a part goes.
    in_the_way : float
        The chance that an obstacle stands across a carry path: on the line from a part to
        where it goes, rather than anywhere on the table.
    every_order : bool
        Scenes take the orders the task allows in turn (else the learned order, or half of
        the time another allowed one).
    passages : int
        How many narrow passages a scene has: two tall tools standing either side of a
        carry path, parallel to it, ``passage_gap`` (m, a range) apart, ``passage_height``
        (m, a range) high; they count among ``obstacles``.
    wrist_room : float or None
        m: a tool that rises above a gripper coming down onto a part, or setting one down
        at its goal, keeps this far from the cup's centre there (see :func:`wrist_room_gap`);
        None: no such rule.
    attempts : int
        How many random layouts a scene may draw before one keeps every rule (a crowded
        level draws many).
    part_goal_gap : float or None
        m: a part waiting on the table keeps this far from where another part goes.
    """

    name: str
    _: KW_ONLY
    max_shift: float
    max_turn_deg: float
    obstacles: tuple
    obstacle_height: tuple
    obstacle_clearance: float
    in_the_way: float = 0.0
    every_order: bool = False
    passages: int = 0
    passage_gap: tuple = (0.14, 0.22)
    passage_height: tuple = (0.20, 0.35)
    wrist_room: float | None = None
    attempts: int = 500
    part_goal_gap: float | None = _OBJECT_GAP

    def scene(self, scenario: Scenario, rng, *, camera_xyz=None) -> Scenario:
        """A randomised scene of this level from ``scenario`` (:func:`random_scene`)."""
        return random_scene(scenario, rng, max_shift=self.max_shift, max_turn_deg=self.max_turn_deg,
                            obstacles=self.obstacles, camera_xyz=camera_xyz,
                            obstacle_clearance=self.obstacle_clearance, obstacle_height=self.obstacle_height,
                            in_the_way=self.in_the_way, passages=self.passages, passage_gap=self.passage_gap,
                            passage_height=self.passage_height, wrist_room=self.wrist_room,
                            attempts=self.attempts, part_goal_gap=self.part_goal_gap)


# A top-down suction grasp needs the column above the cup free from 2 cm over the cup face
# (where the standard gripper's 90 mm body starts) up to the wrist: the body's 45 mm
# radius, the 5 mm verification grows every obstacle by, and 5 mm of perception.
WRIST_ROOM = 0.055
GRIPPER_BODY_RISE = 0.02

DIFFICULTIES = {
    # The paper's setting: parts moved and turned a little, low tools kept away.
    "paper": Difficulty("paper", max_shift=0.10, max_turn_deg=45.0, obstacles=(0, 2),
                        obstacle_height=(0.03, 0.12), obstacle_clearance=0.04),
    # A collaborator's day: parts set down turned any way, tall things left in the carry
    # paths, a tool close beside a part.
    "hard": Difficulty("hard", max_shift=0.15, max_turn_deg=180.0, obstacles=(0, 3),
                       obstacle_height=(0.02, 0.30), obstacle_clearance=0.025, in_the_way=0.5,
                       every_order=True, wrist_room=WRIST_ROOM),
    # A bench at the end of a shift: four to six tools up to 35 cm high, half of them in
    # the carry paths, one pair of tall ones making a narrow passage a part must go through.
    "cluttered": Difficulty("cluttered", max_shift=0.15, max_turn_deg=180.0, obstacles=(4, 6),
                            obstacle_height=(0.02, 0.35), obstacle_clearance=0.025, in_the_way=0.5,
                            every_order=True, passages=1, wrist_room=WRIST_ROOM, attempts=5000),
}


def obstacle_size(rng, part_sizes, heights: tuple = (0.03, 0.12)) -> tuple:
    """A box size (l, w, h) clearly unlike every part's (canonical, l >= w), its height
    in ``heights`` (m)."""
    canonical = [np.r_[np.sort(np.asarray(p)[:2])[::-1], p[2]] for p in part_sizes]
    while True:
        length = rng.uniform(0.06, 0.22)
        size = np.array([length, rng.uniform(0.03, min(length, 0.12)), rng.uniform(*heights)])
        if all(np.max(np.abs(size - c)) > _MIN_DIFFERENCE for c in canonical):
            return tuple(float(v) for v in size)


def random_scene(scenario: Scenario, rng, *, max_shift: float = 0.10, max_turn_deg: float = 45.0,
                 obstacles: tuple = (0, 2), camera_xyz=None, attempts: int = 500,
                 obstacle_clearance: float | None = None, obstacle_height: tuple = (0.03, 0.12),
                 in_the_way: float = 0.0, passages: int = 0, passage_gap: tuple = (0.14, 0.22),
                 passage_height: tuple = (0.20, 0.35), wrist_room: float | None = None,
                 part_goal_gap: float | None = None) -> Scenario:
    """The scenario with every part moved up to ``max_shift`` (m) and turned up to
    ``max_turn_deg``, and between ``obstacles[0]`` and ``obstacles[1]`` boxes added,
    ``obstacle_height`` (m) high.

    Objects keep 2 cm apart. With ``camera_xyz`` (world, m), no object hides any corner
    of a part's top face from the camera. With ``obstacle_clearance`` (m), no obstacle
    comes closer than that to a part or to where the assembled parts will stand around
    the moved base part (the paper's premise: no obstacle on a target). With
    ``part_goal_gap`` (m), no part lies nearer than that to where another goes (it would
    be an obstacle on that target for an order that places the other first). With
    ``in_the_way`` > 0, that share of the obstacles stands across a carry path: centred
    on the line from a part to where it goes (see :class:`Difficulty`). ``passages``
    pairs of tall tools (``passage_height``, m) stand either side of a carry path,
    ``passage_gap`` (m) apart, and count among the obstacles. With ``wrist_room`` (m), a
    tool that rises into the gripper's body over a part or a goal keeps that far from the
    cup's centre there (:func:`wrist_room_gap`): a tool 2.5 cm from a 4 cm part and taller
    than it by the body's rise stands where the wrist must come down, and no top-down
    grasp could reach the part.
    """
    assembly = scenario.assembly
    part_sizes = [spec.size for spec in assembly.parts.values()]
    n_obstacles = int(rng.integers(obstacles[0], obstacles[1] + 1))
    if 2 * passages > n_obstacles:
        raise ScenarioError(f"{passages} passages need {2 * passages} obstacles; the scene has {n_obstacles}")
    for _ in range(attempts):
        parts = {}
        for name, pose in scenario.parts.items():
            radius = max_shift * math.sqrt(rng.random())
            angle = rng.uniform(0, 2 * math.pi)
            parts[name] = ObjectPose(
                xy=(pose.xy[0] + radius * math.cos(angle), pose.xy[1] + radius * math.sin(angle)),
                yaw_deg=pose.yaw_deg + rng.uniform(-max_turn_deg, max_turn_deg), z=pose.z)
        boxes = [Obstacle(name=f"obstacle_{i + 1}", pose=pose, shape=BoxShape(size))
                 for i, (pose, size) in enumerate(
                     tool for _ in range(passages)
                     for tool in _passage(scenario, parts, rng, gap=passage_gap, height=passage_height))]
        for i in range(len(boxes), n_obstacles):
            xy = (rng.uniform(0.5, 1.1), rng.uniform(-0.55, 0.55))
            if in_the_way > 0 and rng.random() < in_the_way:
                xy = _on_a_carry_path(scenario, parts, rng)
            boxes.append(Obstacle(name=f"obstacle_{i + 1}", pose=ObjectPose(xy=xy, yaw_deg=rng.uniform(-90, 90)),
                                  shape=BoxShape(obstacle_size(rng, part_sizes, obstacle_height))))
        candidate = replace(scenario, parts=parts, obstacles=tuple(boxes),
                            source=f"{scenario.source} (randomised)")
        try:
            check_placement(candidate, assembly)
        except ScenarioError:
            continue
        if _min_gap(candidate, assembly) < _OBJECT_GAP:
            continue
        if obstacle_clearance is not None and _obstacle_gap(candidate, assembly) < obstacle_clearance:
            continue
        if part_goal_gap is not None and _part_goal_gap(candidate, assembly) < part_goal_gap:
            continue
        if wrist_room is not None and wrist_room_gap(candidate, assembly) < wrist_room:
            continue
        if camera_xyz is None or _parts_visible(candidate, assembly, np.asarray(camera_xyz, float)):
            return candidate
    raise ScenarioError(f"{scenario.source}: no random scene without overlaps in {attempts} tries")


def goal_footprints(parts: dict, assembly, base_turn_deg: float = 0.0) -> dict:
    """Where each part goes, around the base part at ``parts[assembly.base]``
    (an ObjectPose) turned ``base_turn_deg`` more (a twin of a symmetric base, see
    :func:`base_twin_turns`): part name -> footprint corners, shape (4, 2)."""
    base = parts[assembly.base]
    X_WBase = pose_from_xyz_yaw([*base.xy, 0.0], base.yaw_deg + base_turn_deg)
    out = {}
    for name, X_BP in assembly.goal.items():
        X_WP = X_WBase @ X_BP
        yaw = math.degrees(math.atan2(X_WP.rotation().matrix()[1, 0], X_WP.rotation().matrix()[0, 0]))
        out[name] = footprint_corners(X_WP.translation()[:2], yaw, assembly.parts[name].size)
    return out


def base_twin_turns(assembly) -> list:
    """The turns of the base part (degrees) that look the same to the camera, one per
    period of its symmetry: a box base built at either end is the same assembly (a round
    base: no turn but none)."""
    spec = assembly.parts[assembly.base]
    period = math.degrees(symmetry_period(spec.size, part_yaw_symmetry(spec)))
    return [0.0] if period == 0.0 else [period * k for k in range(round(360.0 / period))]


def built_end_turn(assembly, demo_base_yaw_deg: float, base_yaw_deg: float) -> float:
    """The turn (degrees, one of :func:`base_twin_turns` for a box base) of the base's
    twin at whose end the planner builds: the adaptation turns the demos' goals by the
    smallest turn the base's symmetry allows (:func:`symmetric_yaw_difference`)."""
    spec = assembly.parts[assembly.base]
    turn = math.degrees(symmetric_yaw_difference(math.radians(base_yaw_deg), math.radians(demo_base_yaw_deg),
                                                 spec.size, part_yaw_symmetry(spec)))
    return (demo_base_yaw_deg + turn - base_yaw_deg) % 360.0


def _on_a_carry_path(scenario: Scenario, parts: dict, rng) -> tuple:
    """A point on the line from a part (not the base) to where it goes, a quarter to
    three quarters of the way."""
    assembly = scenario.assembly
    turn = built_end_turn(assembly, scenario.parts[assembly.base].yaw_deg, parts[assembly.base].yaw_deg)
    goals = goal_footprints(parts, assembly, turn)
    name = sorted(goals)[int(rng.integers(len(goals)))]
    start, end = np.asarray(parts[name].xy), np.mean(goals[name], axis=0)[:2]
    return tuple(float(v) for v in start + rng.uniform(0.25, 0.75) * (end - start))


def _passage(scenario: Scenario, parts: dict, rng, *, gap: tuple, height: tuple) -> list:
    """Two tall tools either side of a carry path (a part's line to where it goes), parallel
    to it, a gap in ``gap`` (m) between their inner faces: [(ObjectPose, size), ...]."""
    assembly = scenario.assembly
    turn = built_end_turn(assembly, scenario.parts[assembly.base].yaw_deg, parts[assembly.base].yaw_deg)
    goals = goal_footprints(parts, assembly, turn)
    name = sorted(goals)[int(rng.integers(len(goals)))]
    start, end = np.asarray(parts[name].xy), np.mean(goals[name], axis=0)[:2]
    along = (end - start) / max(float(np.linalg.norm(end - start)), 1e-9)
    across = np.array([-along[1], along[0]])
    middle = start + rng.uniform(0.35, 0.65) * (end - start)
    between = rng.uniform(*gap)
    yaw_deg = math.degrees(math.atan2(along[1], along[0]))
    tools = []
    for side in (-1.0, 1.0):
        size = (float(rng.uniform(0.06, 0.12)), float(rng.uniform(0.03, 0.05)), float(rng.uniform(*height)))
        xy = middle + side * (between / 2 + size[1] / 2) * across
        tools.append((ObjectPose(xy=(float(xy[0]), float(xy[1])), yaw_deg=yaw_deg), size))
    return tools


def shape_scene(seed: int, camera_xyz=None, scenario: Scenario | None = None) -> Scenario:
    """Scene ``seed`` of the mesh-parts product (``scenario``, by default
    :data:`SHAPES_SCENARIO`): every part moved up to 12 cm and turned any amount, one or
    two obstacles, none hiding a part from the camera at ``camera_xyz`` (world, m);
    sensor noise seeded by ``seed``."""
    base = load_scenario(SHAPES_SCENARIO) if scenario is None else scenario
    return random_scene(base, np.random.default_rng(seed), max_shift=0.12, max_turn_deg=180.0, obstacles=(1, 2),
                        camera_xyz=camera_xyz).with_seed(seed)


def start_objects(scenario: Scenario) -> list:
    """The scenario's parts and obstacles as the robot knows them at a demo's start
    (:class:`~workcell.objects.SceneObject`: centre, canonical yaw, size), each where the
    scenario lays it, resting on the table when it gives no ``z``: what a demo recorded
    in that scene stores as its objects."""
    assembly = scenario.assembly
    objects = []
    for name, centre, yaw, size in _boxes(scenario, assembly, scenario.table.top_z):
        symmetry = part_yaw_symmetry(assembly.parts[name]) if name in assembly.parts else None
        yaw, size = canonical_box(yaw, tuple(float(v) for v in size), symmetry)
        objects.append(SceneObject(name, tuple(float(v) for v in centre), float(yaw), tuple(size),
                                   yaw_symmetry=symmetry))
    return objects


def _boxes(scenario: Scenario, assembly, table_z: float = 0.8):
    """Every object as (name, centre (3,), yaw rad, size (3,)), resting on the table."""
    out = []
    for name, pose in scenario.parts.items():
        size = np.asarray(assembly.parts[name].size)
        z = table_z + size[2] / 2 if pose.z is None else pose.z
        out.append((name, np.array([*pose.xy, z]), math.radians(pose.yaw_deg), size))
    for o in scenario.obstacles:
        size = np.asarray(o.size)
        z = table_z + size[2] / 2 if o.pose.z is None else o.pose.z
        out.append((o.name, np.array([*o.pose.xy, z]), math.radians(o.pose.yaw_deg), size))
    return out


def _segment_hits_box(p0, p1, centre, yaw, size) -> bool:
    """Whether the segment p0-p1 passes through the box (slab test in the box frame)."""
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    a, b = R.T @ (p0 - centre), R.T @ (p1 - centre)
    d = b - a
    t0, t1 = 0.0, 1.0
    for k in range(3):
        half = size[k] / 2
        if abs(d[k]) < 1e-12:
            if abs(a[k]) > half:
                return False
            continue
        u, v = sorted(((-half - a[k]) / d[k], (half - a[k]) / d[k]))
        t0, t1 = max(t0, u), min(t1, v)
        if t0 > t1:
            return False
    return True


def _parts_visible(scenario: Scenario, assembly, camera_xyz) -> bool:
    boxes = _boxes(scenario, assembly)
    for name, centre, yaw, size in boxes:
        if name not in scenario.parts:
            continue
        c, s = math.cos(yaw), math.sin(yaw)
        corners = [centre + [c * x - s * y, s * x + c * y, size[2] / 2 - 1e-3]
                   for x in (-size[0] / 2 * 0.9, size[0] / 2 * 0.9)
                   for y in (-size[1] / 2 * 0.9, size[1] / 2 * 0.9)]
        for other, o_centre, o_yaw, o_size in boxes:
            if other != name and any(_segment_hits_box(camera_xyz, p, o_centre, o_yaw, o_size)
                                     for p in corners):
                return False
    return True


def _segment_distance(p, a, b) -> float:
    t = np.clip(np.dot(p - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * (b - a))))


def _inside(p, R) -> bool:
    """Whether the point ``p`` (2,) lies in the footprint ``R`` (4 corners, (4, 2))."""
    edges = [(R[(k + 1) % 4] - R[k], p - R[k]) for k in range(4)]
    signs = [e[0] * d[1] - e[1] * d[0] for e, d in edges]  # z of the 2-D cross products
    return all(v >= 0 for v in signs) or all(v <= 0 for v in signs)


def _footprint_gap(P, Q) -> float:
    """Distance between two footprints (4 corners each, m); 0 when they overlap."""
    P, Q = np.asarray(P, float)[:, :2], np.asarray(Q, float)[:, :2]
    if any(_inside(p, Q) for p in P) or any(_inside(q, P) for q in Q):
        return 0.0
    return min(_segment_distance(p, B[k], B[(k + 1) % 4]) for A, B in ((P, Q), (Q, P)) for p in A for k in range(4))


def _obstacle_gap(scenario: Scenario, assembly) -> float:
    """Smallest distance from an obstacle to a part, or to a part at its goal around the
    scene's base part at either of its ends (where the planner builds depends on how far
    the base is turned from the demos', which the scene does not decide)."""
    keep_off = [footprint_corners(p.xy, p.yaw_deg, assembly.parts[n].size) for n, p in scenario.parts.items()]
    for turn in base_twin_turns(assembly):
        keep_off += list(goal_footprints(scenario.parts, assembly, turn).values())
    return min((_footprint_gap(footprint_corners(o.pose.xy, o.pose.yaw_deg, o.size), f)
                for o in scenario.obstacles for f in keep_off), default=math.inf)


def wrist_room_gap(scenario: Scenario, assembly, rise: float = GRIPPER_BODY_RISE) -> float:
    """m: the smallest horizontal distance from a cup's centre, over a part where it lies
    or over a goal (around the base at either of its ends), to a tool whose top is above
    ``rise`` over the cup face there (the part's top): how much room the gripper's body
    and the wrist have coming down. inf when no tool rises so high."""
    gaps = [math.inf]
    places = [(np.asarray(p.xy, float), assembly.parts[n].size[2]) for n, p in scenario.parts.items()]
    base_half = assembly.parts[assembly.base].size[2] / 2
    for turn in base_twin_turns(assembly):
        for name, corners in goal_footprints(scenario.parts, assembly, turn).items():
            top = base_half + float(assembly.goal[name].translation()[2]) + assembly.parts[name].size[2] / 2
            places.append((np.mean(corners, axis=0)[:2], top))
    for o in scenario.obstacles:
        footprint = footprint_corners(o.pose.xy, o.pose.yaw_deg, o.size)
        for centre, top in places:
            if o.size[2] > top + rise:
                gaps.append(_point_gap(centre, footprint))
    return min(gaps)


def _point_gap(p, F) -> float:
    """Distance from the point ``p`` (2,) to the footprint ``F`` (4 corners); 0 inside it."""
    F = np.asarray(F, float)[:, :2]
    if _inside(p, F):
        return 0.0
    return min(_segment_distance(p, F[k], F[(k + 1) % 4]) for k in range(4))


def _part_goal_gap(scenario: Scenario, assembly) -> float:
    """Smallest distance from a part waiting on the table to where another part goes
    (around the base at either of its ends): a part lying on another's goal is an
    obstacle on a target for every order that places the other first."""
    gap = math.inf
    for turn in base_twin_turns(assembly):
        goals = goal_footprints(scenario.parts, assembly, turn)
        for name, pose in scenario.parts.items():
            if name == assembly.base:
                continue
            footprint = footprint_corners(pose.xy, pose.yaw_deg, assembly.parts[name].size)
            gap = min([gap, *(_footprint_gap(footprint, goal) for other, goal in goals.items() if other != name)])
    return gap


def _min_gap(scenario: Scenario, assembly) -> float:
    """Smallest distance between the footprints of any two objects (m)."""
    footprints = [footprint_corners(p.xy, p.yaw_deg, assembly.parts[n].size) for n, p in scenario.parts.items()]
    footprints += [footprint_corners(o.pose.xy, o.pose.yaw_deg, o.size) for o in scenario.obstacles]
    gap = np.inf
    for i in range(len(footprints)):
        for j in range(i + 1, len(footprints)):
            for P, Q in ((footprints[i], footprints[j]), (footprints[j], footprints[i])):
                for p in P:
                    for k in range(4):
                        gap = min(gap, _segment_distance(p, Q[k], Q[(k + 1) % 4]))
    return float(gap)
