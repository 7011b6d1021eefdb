"""Vacuum grippers: hold a part only when On and the cup sits on it.

A held part is coupled to the cup by a spring-damper at the seal point (the cup's seal
and bellows; see :func:`coupling_gains`): a Drake bushing between the cup face and the
part, slack until the cup grips. That is how a real suction cup holds: a heavy part held
off-centre sags and may swing a little, and a pull beyond the cup's holding force (for
instance the part caught on an obstacle) tears it off.

Attach rule, checked before every plant step while the command is On and nothing is
held: the cup axis points into one face of a part within ``max_tilt_deg`` and the cup face
is within ``attach_distance`` of the face's plane; on a box, the centre of every cup of the
gripper (``cups``; one 40 mm cup by default, others in :mod:`workcell.grippers`) lies over
the face; on a mesh part the face is one of its grasp faces (the flat upward faces of the
catalogue, :attr:`workcell.assembly.PartSpec.grasp_faces`) and every cup, a disc, lies on
it. The part is then pulled flush against the cup. Switching Off
releases it at the next step.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import BodyIndex, FixedOffsetFrame, LinearBushingRollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from workcell.poses import vector_length

__all__ = ["SuctionParams", "SuctionCup", "HeldPart", "Suction", "HeldState", "add_couplings", "coupling_gains",
           "swing_per_acceleration", "seal_face", "seal_grasp_face", "seal_on", "disc_inside", "CUP_RADIUS",
           "COUPLING_CHECK_PERIOD"]

CUP_RADIUS = 0.02  # m: the 40 mm cups of models/suction_gripper
COUPLING_CHECK_PERIOD = 0.05  # s: at most this long between two Suction.keep_clear_of_gimbal_lock
# A slack coupling's pitch past this is set back to 0. 60 degrees from gimbal lock and
# checked every COUPLING_CHECK_PERIOD, it stays clear of it as long as the cup turns
# against the part at less than 20 rad/s (a UR10's wrist turns at most 3.2 rad/s).
_REALIGN_SIN_PITCH = 0.5  # sin(30 degrees)
_FACE_NORMALS = np.vstack([np.eye(3), -np.eye(3)])  # +x, +y, +z, -x, -y, -z


@dataclass(frozen=True)
class SuctionParams:
    """Physical constants of a gripper's vacuum cups (by default one 40 mm cup; a
    gripper's own come from :meth:`workcell.grippers.Gripper.suction_params`).

    Attributes
    ----------
    attach_distance : float
        m; how far the cup face may be from a part face and still seal.
    max_tilt_deg : float
        Largest angle between cup axis and face normal that still seals.
    frequency_hz, rotational_frequency_hz : float
        Natural frequencies of the held part on the cup, translating and tilting. The
        stiffnesses follow from them and the part's mass and inertia seen at the seal
        point, so that every part, held anywhere, sags and swings alike.
    damping_ratio : float
        Of both couplings.
    stability_margin : float
        The coupling is explicit in the plant's step h: its frequencies are capped at
        ``stability_margin / h`` (rad/s).
    max_force : float
        N; the gripper's holding force, all cups together (one 40 mm cup at -0.7 bar:
        about 88 N).
    max_peel_deg : float
        A held part twisted on its cup by more than this has peeled the seal open and
        falls (:meth:`Suction.keep_clear_of_gimbal_lock`).
    cups : tuple of (x, y, radius)
        m; each cup's centre in the TCP frame's xy and its radius: on a box every cup's
        centre must lie over the face, on a mesh part's grasp face every cup's disc.
    """

    attach_distance: float = 0.003
    max_tilt_deg: float = 15.0
    frequency_hz: float = 40.0
    rotational_frequency_hz: float = 12.0
    damping_ratio: float = 0.7
    stability_margin: float = 0.5
    max_force: float = 88.0
    cups: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, CUP_RADIUS),)
    max_peel_deg: float = 45.0


@dataclass(frozen=True)
class SuctionCup:
    """One gripper: the plant body carrying the cup and the TCP (cup face) in that body."""

    name: str
    body_index: object  # BodyIndex
    X_BT: RigidTransform


@dataclass(frozen=True)
class HeldPart:
    """A part that can be picked: its plant body, bounding box size (m), mass (kg).

    ``inertia`` (array shape (3, 3), kg m^2, about the centre of mass) and
    ``center_of_mass`` (array shape (3,), in the part's frame) default to a uniform box's;
    ``faces``, a mesh part's grasp faces as (height z of the face in the part's frame,
    polygon array shape (m, 2) in its xy), to None: a box, sealed on any of its six faces.
    """

    name: str
    body_index: BodyIndex
    _: KW_ONLY
    size: np.ndarray
    mass: float
    inertia: np.ndarray | None = None
    center_of_mass: np.ndarray | None = None
    faces: tuple | None = None

    def __post_init__(self):
        if self.inertia is None:
            a, b, h = np.asarray(self.size, dtype=float)
            object.__setattr__(self, "inertia", self.mass / 12.0 * np.diag([b**2 + h**2, a**2 + h**2, a**2 + b**2]))
        if self.center_of_mass is None:
            object.__setattr__(self, "center_of_mass", np.zeros(3))

    @staticmethod
    def of(spec, body_index) -> "HeldPart":
        """The held part of a catalogue part (:class:`workcell.assembly.PartSpec`)."""
        faces = None
        if spec.shape == "mesh":
            faces = tuple((float(centre[2]), np.asarray(outline, float))
                          for (centre, _), outline in zip(spec.grasp_faces, spec.grasp_outlines))
        return HeldPart(spec.name, body_index, size=np.asarray(spec.size, float), mass=spec.mass,
                        inertia=np.asarray(spec.inertia, float), center_of_mass=np.asarray(spec.center_of_mass, float),
                        faces=faces)


def coupling_gains(mass: float, inertia, p_CQ, time_step: float, params: SuctionParams):
    """Stiffness and damping (k, c, k_rot, c_rot) of a part held at ``p_CQ``.

    ``inertia`` (array shape (3, 3)) is the part's about its centre of mass, ``p_CQ`` the
    seal point from the centre of mass (both in the part's axes). The mass and inertia
    that the cup feels there set the gains for the wanted frequencies.
    """
    inertia = np.asarray(inertia, dtype=float)
    r = np.asarray(p_CQ, dtype=float)
    r_cross = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    mobility = np.eye(3) / mass + r_cross @ np.linalg.inv(inertia) @ r_cross.T
    effective_mass = 1.0 / np.linalg.eigvalsh(mobility).max()
    inertia_at_seal = np.linalg.eigvalsh(inertia + mass * (r @ r * np.eye(3) - np.outer(r, r))).min()
    cap = params.stability_margin / time_step
    w = min(2 * math.pi * params.frequency_hz, cap)
    w_rot = min(2 * math.pi * params.rotational_frequency_hz, cap)
    zeta = params.damping_ratio
    return (effective_mass * w**2, 2 * zeta * w * effective_mass,
            inertia_at_seal * w_rot**2, 2 * zeta * w_rot * inertia_at_seal)


def swing_per_acceleration(spec, time_step: float, params: SuctionParams | None = None) -> float:
    """How far a part held on the centre of its top face tilts on the cup per unit of
    sideways acceleration, rad per m/s^2: the steady tilt ``m a d / k_rot`` of the
    coupling (``d``: the centre of mass below the seal). ``spec`` is a
    :class:`workcell.assembly.PartSpec` (``mass``, ``size``, ``center_of_mass``, ``inertia``)."""
    params = params or SuctionParams()
    p_CQ = np.array([0.0, 0.0, spec.size[2] / 2]) - np.asarray(spec.center_of_mass, dtype=float)
    _, _, k_rot, _ = coupling_gains(spec.mass, spec.inertia, p_CQ, time_step, params)
    return float(spec.mass * abs(p_CQ[2]) / k_rot)


def seal_face(X_PT: RigidTransform, size: np.ndarray, params: SuctionParams):
    """The face of a box (frame P, ``size``) that a cup at ``X_PT`` seals on, or None.

    Returns
    -------
    tuple (normal, gap) or None
        ``normal``, array shape (3,), the face's outward normal in P; ``gap`` the cup
        face's distance from the face plane (m, negative when pressed in).
    """
    axis_P = X_PT.rotation().col(2)
    p_PT = X_PT.translation()
    half = np.asarray(size) / 2
    k = int(np.argmin(_FACE_NORMALS @ axis_P))
    normal = _FACE_NORMALS[k]
    if -normal @ axis_P < math.cos(math.radians(params.max_tilt_deg)):
        return None
    i = k % 3
    gap = normal @ p_PT - half[i]
    others = [j for j in range(3) if j != i]
    if abs(gap) > params.attach_distance:
        return None
    for p_PC in _cup_centres(X_PT, params):
        if np.any(np.abs(p_PC[others]) > half[others]):
            return None
    return normal, gap


def seal_grasp_face(X_PT: RigidTransform, faces, params: SuctionParams):
    """The grasp face of a mesh part (frame P) that a cup at ``X_PT`` seals on, or None.

    ``faces`` are (height z, polygon array shape (m, 2)) of the part's flat upward faces
    (see :class:`HeldPart`); the cup seals when its axis points down into a face within
    ``max_tilt_deg``, its face is within ``attach_distance`` of the face's plane and its
    every cup's disc lies on the face.

    Returns
    -------
    tuple (normal, gap) or None
        As :func:`seal_face`: ``normal`` is +z.
    """
    axis_P = X_PT.rotation().col(2)
    if -axis_P[2] < math.cos(math.radians(params.max_tilt_deg)):
        return None
    p_PT = X_PT.translation()
    cups = [(p_PC[:2], radius) for p_PC, (_, _, radius) in zip(_cup_centres(X_PT, params), params.cups)]
    best = None
    for z, polygon in faces:
        gap = p_PT[2] - z
        if abs(gap) <= params.attach_distance and (best is None or abs(gap) < abs(best)) \
                and all(disc_inside(centre, radius, polygon) for centre, radius in cups):
            best = gap
    return None if best is None else (np.array([0.0, 0.0, 1.0]), best)


def seal_on(X_PT: RigidTransform, *, size, faces, params: SuctionParams):
    """The face a cup at ``X_PT`` seals on, by the part's shape: a box of ``size`` (any
    face, :func:`seal_face`) when ``faces`` is None, else a mesh part's grasp faces
    (:func:`seal_grasp_face`). (normal, gap) or None."""
    return seal_face(X_PT, size, params) if faces is None else seal_grasp_face(X_PT, faces, params)


def _cup_centres(X_PT: RigidTransform, params: SuctionParams) -> list[np.ndarray]:
    """Each cup's centre in the part's frame P, arrays shape (3,), with the TCP at ``X_PT``
    (a cup at the TCP is the TCP's position itself)."""
    return [np.asarray(X_PT.translation() if x == 0.0 and y == 0.0 else X_PT @ np.array([x, y, 0.0]), dtype=float)
            for x, y, _ in params.cups]


def disc_inside(centre: np.ndarray, radius: float, polygon: np.ndarray) -> bool:
    """Whether the disc lies inside the simple polygon (array shape (m, 2))."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    # Inside: a ray to +x crosses the boundary an odd number of times.
    straddles = (a[:, 1] > centre[1]) != (b[:, 1] > centre[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (centre[1] - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    if np.count_nonzero(straddles & (x_cross > centre[0])) % 2 == 0:
        return False
    edge = b - a
    t = np.clip(np.einsum("ij,ij->i", centre - a, edge) / np.einsum("ij,ij->i", edge, edge), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * edge - centre, axis=1))) >= radius


def add_couplings(plant, tcp_frames: dict, part_bodies: dict) -> dict:
    """A cup-to-part coupling for every cup and every part: Drake's
    ``LinearBushingRollPitchYaw`` between the cup's TCP frame and a frame on the part,
    slack (all gains zero) until the cup grips the part. Call before ``Finalize()``.

    Parameters
    ----------
    plant : MultibodyPlant
    tcp_frames : dict of cup name -> Frame
        The cup face's frame, z out of the cup.
    part_bodies : dict of part name -> Body

    Returns
    -------
    dict of (cup name, part name) -> (FixedOffsetFrame, LinearBushingRollPitchYaw)
        The frame on the part that the TCP is held at (placed at the grip) and the bushing.
    """
    couplings = {}
    zero = np.zeros(3)
    for cup, tcp in tcp_frames.items():
        for part, body in part_bodies.items():
            seal = plant.AddFrame(FixedOffsetFrame(f"{cup}_cup_seal", body.body_frame(), RigidTransform()))
            bushing = plant.AddForceElement(LinearBushingRollPitchYaw(tcp, seal, zero, zero, zero, zero))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
            couplings[cup, part] = (seal, bushing)
    return couplings


class HeldState:
    """What each cup holds, kept in the context as the parameters of two of Drake's C++
    ``ConstantVectorSource`` systems (no events, no Python per step): :class:`Suction`
    sets them between the plant's steps.

    C++ systems, not a Python ``LeafSystem``: pydrake never frees a diagram that holds a
    Python system, and a station is built for every execution and every view of a scene.

    Output ports (of ``held_source``)
    ---------------------------------
    held : vector, shape (n_cups,)
        Index into the parts of the part each cup holds, -1 for none.
    """

    def __init__(self, builder: DiagramBuilder, n_cups: int) -> None:
        self.held_source = ConstantVectorSource(np.full(n_cups, -1.0))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        self.held_source.set_name("suction_held")
        # 1 where a cup has lost its part (torn off) and has not been switched Off since.
        self.lost_source = ConstantVectorSource(np.zeros(n_cups))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        self.lost_source.set_name("suction_lost")
        builder.AddSystem(self.held_source)
        builder.AddSystem(self.lost_source)

    def held_output(self):
        """The ``held`` output port (vector, shape (n_cups,))."""
        return self.held_source.get_output_port()

    def held(self, context) -> np.ndarray:
        """Part index per cup (-1 none), array shape (n_cups,); ``context`` is the root context."""
        return self.held_source.get_source_value(self.held_source.GetMyContextFromRoot(context)).value()  # type: ignore[return-value]  # pydrake's stub: ndarray[float64, ...] is no ndarray type

    def lost(self, context) -> np.ndarray:
        """1 per cup that lost its part, array shape (n_cups,); ``context`` is the root context."""
        return self.lost_source.get_source_value(self.lost_source.GetMyContextFromRoot(context)).value()  # type: ignore[return-value]  # pydrake's stub: ndarray[float64, ...] is no ndarray type

    def set_held(self, context, held, lost) -> None:
        """Set ``held`` and ``lost`` (arrays, shape (n_cups,)) in the root ``context``."""
        self.held_source.get_mutable_source_value(
            self.held_source.GetMyMutableContextFromRoot(context)).SetFromVector(held)
        self.lost_source.get_mutable_source_value(
            self.lost_source.GetMyMutableContextFromRoot(context)).SetFromVector(lost)


class Suction:
    """The cups of a cell: grip, hold and release, applied between the plant's steps.

    Each (cup, part) pair has a bushing in the plant (:func:`add_couplings`), slack until
    the cup grips the part: then its frame on the part is put where the cup face is
    (pulled flush onto the face) and its gains set for the part held there
    (:func:`coupling_gains`). The plant applies the coupling in C++ at every step
    (explicitly, as a force element), so no Python runs at the steps in which nothing
    changes. Drake sets a force element's gains and a frame's pose only in the context's
    parameters, which an event cannot write: whoever steps the simulator calls
    :meth:`update` before every step in which a cup is On or holds a part
    (:meth:`needs_update`), as :class:`workcell.execution.Executor` does.

    Parameters
    ----------
    plant : MultibodyPlant
    cups : list of SuctionCup
    parts : list of HeldPart
    couplings : dict
        From :func:`add_couplings`, keyed by (cup name, part name).
    held_state : HeldState
        In the same diagram as the plant.
    time_step : float
        The plant's step (s): the coupling is explicit in it (see :func:`coupling_gains`).
    params : SuctionParams
    """

    def __init__(self, plant, *, cups: list, parts: list, couplings: dict, held_state: HeldState, time_step: float,
                 params: SuctionParams = SuctionParams()):
        self.plant = plant
        self.cups = list(cups)
        self.parts = list(parts)
        self.params = params
        self.time_step = time_step
        self.held_state = held_state
        self._couplings = [[couplings[cup.name, part.name] for part in self.parts] for cup in self.cups]

    def held(self, context) -> np.ndarray:
        """Part index each cup holds (-1 none), array shape (n_cups,); ``context`` is the
        root context."""
        return self.held_state.held(context)

    def needs_update(self, context, command) -> bool:
        """Whether the step about to be taken, with ``command`` (array shape (n_cups,)),
        needs :meth:`update`: a cup holds a part, is On, or has lost its part (switched
        Off now, it may seal again)."""
        return (max(self.held_state.held(context)) >= 0 or max(command) >= 0.5
                or max(self.held_state.lost(context)) > 0)

    def update(self, context, command) -> None:
        """Grip, hold or release per cup for the plant's next step, from the state in
        ``context`` (the root context, between two steps) and ``command`` (array shape
        (n_cups,), > 0.5 On).

        A cup that is Off releases what it holds; a held part pulled harder than the cup's
        holding force is torn off, and that cup seals again only after it has been
        switched Off (its vacuum is lost; a part too heavy for it is not picked up again
        and again as it falls); a cup that is On and holds nothing grips the part it
        seals on (:func:`seal_face`, :func:`seal_grasp_face`), if any."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        held = self.held_state.held(context).copy()
        lost = self.held_state.lost(context).copy()
        taken = {int(k) for k in held if k >= 0}
        changed = False
        for i in range(len(self.cups)):
            k = int(held[i])
            if command[i] < 0.5:
                if k >= 0:
                    self._slacken(plant_context, i, k)
                    held[i], changed = -1.0, True
                if lost[i]:
                    lost[i], changed = 0.0, True
            elif k >= 0:
                _, bushing = self._couplings[i][k]
                force = bushing.CalcBushingSpatialForceOnFrameC(plant_context).translational()
                if vector_length(force) > self.params.max_force:  # torn off the cup
                    self._slacken(plant_context, i, k)
                    held[i], lost[i], changed = -1.0, 1.0, True
            elif not lost[i]:
                gripped = self._grip(plant_context, i, taken)
                if gripped is not None:
                    k, X_PT_flush, gains = gripped
                    seal, bushing = self._couplings[i][k]
                    seal.SetPoseInParentFrame(plant_context, X_PT_flush)
                    _set_gains(plant_context, bushing, gains)
                    held[i], changed = float(k), True
                    taken.add(k)
        if changed:
            self.held_state.set_held(context, held, lost)

    def keep_clear_of_gimbal_lock(self, context) -> None:
        """Keep every coupling far from the pitch of 90 degrees where Drake's
        ``LinearBushingRollPitchYaw`` cannot tell its angle rates and stops the simulation
        (gimbal lock). ``context`` is the root context, between two steps; whoever steps
        calls this at least every :data:`COUPLING_CHECK_PERIOD` s of simulated time, as
        :class:`workcell.execution.Executor` does.

        A slack coupling (a cup that does not hold that part: every gain zero, no force
        at any angle) whose frames have turned past a pitch of 30 degrees has its frame on
        the part put where the cup face is now: pitch 0 again, and no force changes. A
        held part twisted on its cup past ``max_peel_deg`` has peeled the seal open: it
        is torn off, as by a pull beyond the holding force, long before its coupling
        could reach gimbal lock."""
        plant = self.plant
        plant_context = plant.GetMyMutableContextFromRoot(context)
        held = self.held_state.held(context).copy()
        lost = self.held_state.lost(context).copy()
        cos_peel = math.cos(math.radians(self.params.max_peel_deg))
        peeled = False
        for i, cup in enumerate(self.cups):
            X_WT = plant.EvalBodyPoseInWorld(plant_context, plant.get_body(cup.body_index)) @ cup.X_BT
            R_TW = X_WT.rotation().inverse()
            for k, part in enumerate(self.parts):
                seal, _ = self._couplings[i][k]
                X_WP = plant.EvalBodyPoseInWorld(plant_context, plant.get_body(part.body_index))
                R_TS = (R_TW @ X_WP.rotation() @ seal.CalcPoseInBodyFrame(plant_context).rotation()).matrix()
                if int(held[i]) == k:
                    if (np.trace(R_TS) - 1.0) / 2.0 < cos_peel:
                        self._slacken(plant_context, i, k)
                        held[i], lost[i], peeled = -1.0, 1.0, True
                    continue
                if abs(R_TS[2, 0]) > _REALIGN_SIN_PITCH:  # R[2, 0] = -sin(pitch) of Drake's roll-pitch-yaw
                    seal.SetPoseInParentFrame(plant_context, X_WP.inverse() @ X_WT)
        if peeled:
            self.held_state.set_held(context, held, lost)

    def _slacken(self, plant_context, i: int, k: int) -> None:
        _set_gains(plant_context, self._couplings[i][k][1], (0.0, 0.0, 0.0, 0.0))

    def _grip(self, plant_context, i: int, taken: set):
        """The part cup ``i`` seals on now, if any: (part index, X_PT flush, gains)."""
        plant = self.plant
        cup = self.cups[i]
        X_WT = plant.EvalBodyPoseInWorld(plant_context, plant.get_body(cup.body_index)) @ cup.X_BT
        best = None
        for k, part in enumerate(self.parts):
            if k in taken:
                continue
            X_PT = plant.EvalBodyPoseInWorld(plant_context, plant.get_body(part.body_index)).inverse() @ X_WT
            seal = seal_on(X_PT, size=part.size, faces=part.faces, params=self.params)
            if seal is not None and (best is None or abs(seal[1]) < abs(best[1][1])):
                best = (k, seal, X_PT)
        if best is None:
            return None
        k, (normal, gap), X_PT = best
        X_PT_flush = RigidTransform(X_PT.rotation(), X_PT.translation() - gap * normal)
        part = self.parts[k]
        gains = coupling_gains(part.mass, part.inertia, X_PT_flush.translation() - part.center_of_mass,
                               self.time_step, self.params)
        return k, X_PT_flush, gains


def _set_gains(plant_context, bushing, gains) -> None:
    """Set ``bushing``'s gains (k, c, k_rot, c_rot) of :func:`coupling_gains`, the same
    on every axis; zeros make it slack."""
    stiffness, damping, rotational_stiffness, rotational_damping = gains
    bushing.SetForceStiffnessConstants(plant_context, np.full(3, stiffness))
    bushing.SetForceDampingConstants(plant_context, np.full(3, damping))
    bushing.SetTorqueStiffnessConstants(plant_context, np.full(3, rotational_stiffness))
    bushing.SetTorqueDampingConstants(plant_context, np.full(3, rotational_damping))
