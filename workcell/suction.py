"""Vacuum grippers as a Drake system: hold a part only when On and the cup sits on it.

A held part is coupled to the cup by a spring-damper wrench at the seal point (the
cup's seal and bellows; see :func:`coupling_gains`), applied to the part and, opposite, to the gripper through the plant's
externally-applied-force port. That is how a real suction cup holds: a heavy part held
off-centre sags and may swing a little, and a pull beyond the cup's holding force (for
instance the part caught on an obstacle) tears it off.

Attach rule, checked every plant step while the command is On and nothing is held: the
cup axis points into one face of a part within ``max_tilt_deg`` and the cup face is within
``attach_distance`` of the face's plane; on a box, the cup face centre lies over the face;
on a mesh part the face is one of its grasp faces (the flat upward faces of the catalogue,
:attr:`workcell.assembly.PartSpec.grasp_faces`) and the whole cup, a disc of
``cup_radius``, lies on it. The part is then pulled flush against the cup. Switching Off
releases it at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

__all__ = ["SuctionParams", "SuctionCup", "HeldPart", "SuctionGrippers", "coupling_gains", "swing_per_acceleration",
           "seal_face",
           "seal_grasp_face", "CUP_RADIUS"]

CUP_RADIUS = 0.02  # m: the 40 mm cups of models/suction_gripper
_FACE_NORMALS = np.vstack([np.eye(3), -np.eye(3)])  # +x, +y, +z, -x, -y, -z
_SLOT = 24  # state entries per cup (see SuctionGrippers.__init__)
_WRENCH = 12  # where a slot's wrench begins


@dataclass(frozen=True)
class SuctionParams:
    """Physical constants of the 40 mm vacuum cups.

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
        N; the cup's holding force (40 mm cup at -0.7 bar: about 88 N).
    cup_radius : float
        m; on a mesh part's grasp face the whole cup disc must lie on the face.
    """

    attach_distance: float = 0.003
    max_tilt_deg: float = 15.0
    frequency_hz: float = 40.0
    rotational_frequency_hz: float = 12.0
    damping_ratio: float = 0.7
    stability_margin: float = 0.5
    max_force: float = 88.0
    cup_radius: float = CUP_RADIUS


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
    body_index: object  # BodyIndex
    size: np.ndarray
    mass: float
    inertia: np.ndarray = None
    center_of_mass: np.ndarray = None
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
        return HeldPart(spec.name, body_index, np.asarray(spec.size, float), spec.mass,
                        np.asarray(spec.inertia, float), np.asarray(spec.center_of_mass, float), faces)


def _cross(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (numpy's is slow for a single pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _pose_to_vector(X: RigidTransform) -> np.ndarray:
    q = X.rotation().ToQuaternion()
    return np.concatenate([[q.w(), q.x(), q.y(), q.z()], X.translation()])


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix, shape (3, 3), of the quaternion ``q`` = (w, x, y, z), any norm."""
    w, x, y, z = q / np.sqrt(q @ q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """Angle times axis, shape (3,), of the rotation matrix ``R`` (an angle below pi)."""
    vee = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2  # sin(angle) axis
    sin = math.sqrt(vee @ vee)
    angle = math.atan2(sin, (R[0, 0] + R[1, 1] + R[2, 2] - 1) / 2)
    return vee * (angle / sin if sin > 1e-12 else 1.0)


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
    if abs(gap) > params.attach_distance or np.any(np.abs(p_PT[others]) > half[others]):
        return None
    return normal, gap


def seal_grasp_face(X_PT: RigidTransform, faces, params: SuctionParams):
    """The grasp face of a mesh part (frame P) that a cup at ``X_PT`` seals on, or None.

    ``faces`` are (height z, polygon array shape (m, 2)) of the part's flat upward faces
    (see :class:`HeldPart`); the cup seals when its axis points down into a face within
    ``max_tilt_deg``, its face is within ``attach_distance`` of the face's plane and its
    whole disc lies on the face.

    Returns
    -------
    tuple (normal, gap) or None
        As :func:`seal_face`: ``normal`` is +z.
    """
    axis_P = X_PT.rotation().col(2)
    if -axis_P[2] < math.cos(math.radians(params.max_tilt_deg)):
        return None
    p_PT = X_PT.translation()
    best = None
    for z, polygon in faces:
        gap = p_PT[2] - z
        if abs(gap) <= params.attach_distance and (best is None or abs(gap) < abs(best)) \
                and _disc_inside(p_PT[:2], params.cup_radius, polygon):
            best = gap
    return None if best is None else (np.array([0.0, 0.0, 1.0]), best)


def _disc_inside(centre: np.ndarray, radius: float, polygon: np.ndarray) -> bool:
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


class SuctionGrippers(LeafSystem):
    """Suction for several grippers over several parts.

    Input ports
    -----------
    body_poses, body_spatial_velocities
        From the plant.
    command : vector, shape (n_cups,)
        > 0.5 is On.

    Output ports
    ------------
    spatial_forces
        To the plant's ``applied_spatial_force`` input.
    held : vector, shape (n_cups,)
        Index into ``parts`` of the part each cup holds, -1 for none.

    The plant must step in a discrete update (unsampled outputs, as the station builds
    it): this system's unrestricted update runs before it in each step (see
    :meth:`_update`).
    """

    def __init__(self, cups: list[SuctionCup], parts: list[HeldPart], time_step: float,
                 params: SuctionParams = SuctionParams()):
        super().__init__()
        self.cups = list(cups)
        self.parts = list(parts)
        self.params = params
        n = len(self.cups)
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", AbstractValue.Make([SpatialVelocity()])
        )
        self._command = self.DeclareVectorInputPort("command", n)
        # Per cup: held part index (-1: none), X_TP as (qw, qx, qy, qz, x, y, z), gains;
        # then the wrench to apply over the next step: torque and force on the part (world
        # frame), where it acts on the part (part frame) and on the cup body (its frame).
        # After the cups' slots: the command as it was at the last step (see _update).
        initial = np.r_[np.tile(np.r_[-1.0, 1.0, np.zeros(_SLOT - 2)], n), np.zeros(n)]
        self._time_step = time_step
        self._cup_frames = [(cup.X_BT.rotation().matrix(), cup.X_BT.translation()) for cup in self.cups]
        self._slots = _SLOT * n
        self._state = self.DeclareDiscreteState(initial)
        # What each cup holds, the slots' first entries again: a state of its own, so that
        # the held output (logged every step) is handed out by Drake, no Python call.
        self._held = self.DeclareDiscreteState(np.full(n, -1.0))
        no_forces = AbstractValue.Make([ExternallyAppliedSpatialForce()])
        no_forces.set_value([])
        self._forces = self.DeclareAbstractState(no_forces)
        self.DeclarePeriodicUnrestrictedUpdateEvent(time_step, 0.0, self._update)
        # Handed to the plant by Drake itself: no Python call per step.
        self.DeclareStateOutputPort("spatial_forces", self._forces)
        # What each cup holds in the plant step under way (the last update's).
        self.DeclareStateOutputPort("held", self._held)

    def get_body_poses_input_port(self):
        return self._poses

    def get_body_spatial_velocities_input_port(self):
        return self._velocities

    def get_command_input_port(self):
        return self._command

    # -- helpers -------------------------------------------------------------
    def _tcp(self, poses, i) -> RigidTransform:
        cup = self.cups[i]
        return poses[int(cup.body_index)] @ cup.X_BT

    def _coupling(self, poses, velocities, i, k, X_TP_vec, gains) -> np.ndarray:
        """The wrench cup ``i`` applies to part ``k``, array shape (12,): torque and
        force (world frame) at the seal point, the seal point in the part's frame and in
        the cup body's frame. (In numpy on rotation matrices: this runs every step.)"""
        cup, part = self.cups[i], self.parts[k]
        X_WB = poses[int(cup.body_index)]
        X_WP = poses[int(part.body_index)]
        R_WB, p_WB = X_WB.rotation().matrix(), X_WB.translation()
        R_WP, p_WP = X_WP.rotation().matrix(), X_WP.translation()
        R_BT, p_BT = self._cup_frames[i]
        R_WT, p_WT = R_WB @ R_BT, R_WB @ p_BT + p_WB
        R_TP = _quaternion_matrix(X_TP_vec[:4])
        p_PQ = -R_TP.T @ X_TP_vec[4:7]  # seal point (cup face centre) on the part
        p_WQ = R_WP @ p_PQ + p_WP
        V_B = velocities[int(cup.body_index)]
        V_P = velocities[int(part.body_index)]
        w_B, w_P = V_B.rotational(), V_P.rotational()
        v_T = V_B.translational() + _cross(w_B, p_WT - p_WB)
        v_Q = V_P.translational() + _cross(w_P, p_WQ - p_WP)
        theta_W = _rotation_vector(R_WT @ R_TP @ R_WP.T)
        stiffness, damping, rotational_stiffness, rotational_damping = gains
        force = stiffness * (p_WT - p_WQ) + damping * (v_T - v_Q)
        torque = rotational_stiffness * theta_W + rotational_damping * (w_B - w_P)
        return np.concatenate([torque, force, p_PQ, R_WB.T @ (p_WQ - p_WB)])

    # -- events and outputs ----------------------------------------------------
    def _update(self, context, state):
        """Grip, hold or release per cup, and the coupling wrench of each held part, for
        the plant's step that follows.

        The plant steps in a discrete update, after this unrestricted one (Drake's order
        within a step), from the state this update sees: the wrench computed here is the
        one that step applies, handed over as abstract state. The cups act on the command
        of the step before, as when this update followed the plant's step and its command
        was read before the step: a command takes effect one step after it is given."""
        slots = self._next_slots(context)
        command = self._command.Eval(context)
        xd = context.get_discrete_state(self._state).value()
        if slots is None:  # all Off, nothing held (most steps): nothing to hand over
            if np.array_equal(command, xd[self._slots:]):
                return
            slots = xd[:self._slots]
        else:
            state.get_mutable_abstract_state().get_mutable_value(0).set_value(self._wrenches(slots))
        discrete = state.get_mutable_discrete_state()
        discrete.get_mutable_vector(self._state).SetFromVector(np.r_[slots, command])
        discrete.get_mutable_vector(self._held).SetFromVector(slots[::_SLOT])

    def _next_slots(self, context):
        """The cups' slots after this step's update, array shape (24 n,), or None when they
        stay as they are (all Off and nothing held)."""
        xd = context.get_discrete_state(self._state).value()
        command = xd[self._slots:].tolist()
        held = [int(xd[_SLOT * i]) for i in range(len(self.cups))]
        if max(command) < 0.5 and max(held) < 0:
            return None
        state = xd[:self._slots].copy()
        poses = velocities = None  # every body's, a list each: evaluated only when needed
        held_now = set(held)
        for i in range(len(self.cups)):
            base = _SLOT * i
            if command[i] < 0.5:
                state[base] = -1.0
                continue
            if poses is None:
                poses = self._poses.Eval(context)
            if held[i] >= 0:
                if velocities is None:
                    velocities = self._velocities.Eval(context)
                wrench = self._coupling(poses, velocities, i, held[i], state[base + 1: base + 8],
                                        state[base + 8: base + 12])
                if np.linalg.norm(wrench[3:6]) > self.params.max_force:
                    state[base] = -1.0  # torn off the cup
                else:
                    state[base + _WRENCH: base + _SLOT] = wrench
                continue
            gripped = self._grip(poses, i, held_now)
            if gripped is not None:
                k, X_TP_flush, part_gains = gripped
                if velocities is None:
                    velocities = self._velocities.Eval(context)
                state[base] = k
                state[base + 1: base + 8] = _pose_to_vector(X_TP_flush)
                state[base + 8: base + 12] = part_gains
                state[base + _WRENCH: base + _SLOT] = self._coupling(
                    poses, velocities, i, k, state[base + 1: base + 8], part_gains)
                held_now.add(k)
        return state

    def _grip(self, poses, i: int, taken: set):
        """The part cup ``i`` seals on now, if any: (part index, X_TP flush, gains)."""
        X_WT = self._tcp(poses, i)
        best = None
        for k, part in enumerate(self.parts):
            if k in taken:
                continue
            X_PT = poses[int(part.body_index)].inverse() @ X_WT
            seal = (seal_face(X_PT, part.size, self.params) if part.faces is None
                    else seal_grasp_face(X_PT, part.faces, self.params))
            if seal is not None and (best is None or abs(seal[1]) < abs(best[1][1])):
                best = (k, seal, X_PT)
        if best is None:
            return None
        k, (normal, gap), X_PT = best
        X_PT_flush = RigidTransform(X_PT.rotation(), X_PT.translation() - gap * normal)
        part = self.parts[k]
        gains = coupling_gains(part.mass, part.inertia, X_PT_flush.translation() - part.center_of_mass,
                               self._time_step, self.params)
        return k, X_PT_flush.inverse(), gains

    def _wrenches(self, slots: np.ndarray) -> list:
        """The ExternallyAppliedSpatialForces of the cups' ``slots``: on each held part and,
        opposite, on its cup's body."""
        forces = []
        for i, cup in enumerate(self.cups):
            base = _SLOT * i
            held = int(slots[base])
            if held < 0:
                continue
            torque, force = slots[base + _WRENCH: base + _WRENCH + 3], slots[base + _WRENCH + 3: base + _WRENCH + 6]
            on_part = ExternallyAppliedSpatialForce()
            on_part.body_index = self.parts[held].body_index
            on_part.p_BoBq_B = slots[base + _WRENCH + 6: base + _WRENCH + 9]
            on_part.F_Bq_W = SpatialForce(torque, force)
            on_cup = ExternallyAppliedSpatialForce()
            on_cup.body_index = cup.body_index
            on_cup.p_BoBq_B = slots[base + _WRENCH + 9: base + _SLOT]
            on_cup.F_Bq_W = SpatialForce(-torque, -force)
            forces += [on_part, on_cup]
        return forces
