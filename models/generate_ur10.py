"""Write ``models/ur10/ur10.urdf`` from Universal Robots' published UR10 (CB3) data.

Run ``python models/generate_ur10.py`` after changing a number here; a test checks
that the committed URDF equals what this script writes.

Kinematics
----------
The joints are placed so that forward kinematics from ``base_link`` to ``tool0`` is the
standard DH chain ``prod_i Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` exactly, with
``theta_i`` the joint positions (no offsets). The child frame of joint ``i`` is DH frame
``i - 1`` turned by ``theta_i``; joint ``i + 1`` sits at ``Tz(d_i) Tx(a_i) Rx(alpha_i)``
of it. Note that ros-industrial's ``base_link`` is turned by pi about z against the
controller's base frame; ours is the controller's (DH) base frame itself.

Geometry
--------
Primitive collision shapes (cylinders, capsules) that envelope the real links: radius
0.075 m at the shoulder and upper arm, 0.06 m at the forearm, 0.05 m at the wrists.
The upper arm and forearm tubes are offset along the joint axes as on the real arm
(0.176 m and 0.049 m from the DH line); the DH chain folds these offsets into ``d4``.
"""

from __future__ import annotations

import math
from pathlib import Path

# Universal Robots' DH table for the UR10 (CB3).
D = [0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922]
A = [0.0, -0.612, -0.5723, 0.0, 0.0, 0.0]
ALPHA = [math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0]

JOINTS = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]
LINKS = [
    "base_link",
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
]
POSITION_LIMIT = [2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi]
VELOCITY_LIMIT = [2.0944, 2.0944, math.pi, math.pi, math.pi, math.pi]
EFFORT_LIMIT = [330.0, 330.0, 150.0, 56.0, 56.0, 56.0]
# UR publishes no acceleration limits. These are conservative choices of ours, well
# under what the arm can do (URScript's default movej acceleration is 1.4 rad/s^2; the
# controller allows far more): the heavy proximal joints get less than the wrists.
ACCELERATION_LIMIT = [3.0, 3.0, 4.0, 6.0, 6.0, 6.0]
MASS = {
    "base_link": 4.0,
    "shoulder_link": 7.1,
    "upper_arm_link": 12.7,
    "forearm_link": 4.27,
    "wrist_1_link": 2.0,
    "wrist_2_link": 2.0,
    "wrist_3_link": 0.365,
}
# Position-controller gains per joint (N m/rad, N m s/rad), used by Drake's implicit PD
# controllers in the SAP solver; gravity is compensated by a feed-forward term.
KP = [4.0e4, 4.0e4, 2.0e4, 4.0e3, 4.0e3, 2.0e3]
KD = [1.2e3, 1.2e3, 6.0e2, 6.0e1, 6.0e1, 2.0e1]
UPPER_ARM_OFFSET = 0.176
FOREARM_OFFSET = 0.049

GREY = "0.75 0.75 0.78 1"
DARK = "0.2 0.22 0.25 1"
BLUE = "0.25 0.45 0.7 1"


def _f(x: float) -> str:
    return f"{x:.12g}"


def _cylinder_inertia(mass, radius, length, axis):
    """Diagonal inertia (ixx, iyy, izz) of a solid cylinder along ``axis`` (0, 1 or 2)."""
    axial = 0.5 * mass * radius**2
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    inertia = [transverse, transverse, transverse]
    inertia[axis] = axial
    return inertia


def _shape(kind, name, xyz, rpy, radius, length, color, collision=True):
    """Visual (and collision) elements of a cylinder or capsule."""
    geometry = f'<{kind} radius="{_f(radius)}" length="{_f(length)}"/>'
    origin = f'<origin xyz="{" ".join(map(_f, xyz))}" rpy="{" ".join(map(_f, rpy))}"/>'
    out = [
        f'    <visual name="{name}_visual">{origin}<geometry>{geometry}</geometry>'
        f'<material name="{name}_color"><color rgba="{color}"/></material></visual>'
    ]
    if collision:
        out.append(
            f'    <collision name="{name}_collision">{origin}'
            f"<geometry>{geometry}</geometry></collision>"
        )
    return out


def _segment_x(name, x0, x1, z, radius, color):
    """Capsule along the link frame's x axis from x0 to x1 at height z."""
    length = abs(x1 - x0)
    return _shape(
        "capsule",
        name,
        ((x0 + x1) / 2, 0.0, z),
        (0.0, math.pi / 2, 0.0),
        radius,
        length,
        color,
    )


def _segment_z(name, z0, z1, radius, color, x=0.0):
    """Cylinder along the link frame's z axis from z0 to z1."""
    return _shape("cylinder", name, (x, 0.0, (z0 + z1) / 2), (0, 0, 0), radius, z1 - z0, color)


def _link_geometry():
    """Geometry per link, in the URDF link frames (DH frame i-1 turned by theta_i)."""
    d1, d4, d5, d6 = D[0], D[3], D[4], D[5]
    a2, a3 = A[1], A[2]
    return {
        "base_link": _segment_z("base", 0.0, 0.085, 0.09, DARK),
        # Pan housing (vertical) and shoulder-lift housing (along the lift axis, -y
        # here, at height d1).
        "shoulder_link": _segment_z("pan_housing", 0.07, d1 + 0.06, 0.075, BLUE)
        + _shape(
            "cylinder",
            "lift_housing",
            (0.0, -0.08, d1),
            (math.pi / 2, 0.0, 0.0),
            0.075,
            0.32,
            BLUE,
        ),
        "upper_arm_link": _segment_x("upper_arm", 0.0, a2, UPPER_ARM_OFFSET, 0.075, GREY)
        + _segment_z("elbow_housing", FOREARM_OFFSET - 0.04, UPPER_ARM_OFFSET + 0.075,
                     0.075, BLUE, x=a2),
        "forearm_link": _segment_x("forearm", 0.0, a3, FOREARM_OFFSET, 0.06, GREY),
        "wrist_1_link": _segment_z("wrist_1", FOREARM_OFFSET - 0.06, d4 + 0.05, 0.05, BLUE),
        "wrist_2_link": _segment_z("wrist_2", -0.05, d5, 0.05, BLUE),
        "wrist_3_link": _segment_z("wrist_3", 0.0, d6, 0.045, DARK),
    }


# Centre of mass per link (link frame) and the shape whose inertia it gets.
def _inertials():
    d1, d4, d5, d6 = D[0], D[3], D[4], D[5]
    a2, a3 = A[1], A[2]
    return {
        "base_link": ((0, 0, 0.04), 0.09, 0.085, 2),
        "shoulder_link": ((0, -0.03, d1), 0.075, 0.25, 1),
        "upper_arm_link": ((a2 / 2, 0, UPPER_ARM_OFFSET), 0.075, abs(a2), 0),
        "forearm_link": ((a3 / 2, 0, FOREARM_OFFSET), 0.06, abs(a3), 0),
        "wrist_1_link": ((0, 0, d4 / 2), 0.05, 0.2, 2),
        "wrist_2_link": ((0, 0, d5 / 2), 0.05, 0.16, 2),
        "wrist_3_link": ((0, 0, d6 / 2), 0.045, d6, 2),
    }


def ur10_urdf() -> str:
    geometry = _link_geometry()
    inertials = _inertials()
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by models/generate_ur10.py: edit that script, not this file. -->",
        "<!-- UR10 (CB3): base_link to tool0 is Universal Robots' DH chain exactly. -->",
        '<robot name="ur10" xmlns:drake="http://drake.mit.edu">',
    ]
    for link in LINKS:
        com, radius, length, axis = inertials[link]
        ixx, iyy, izz = _cylinder_inertia(MASS[link], radius, length, axis)
        out.append(f'  <link name="{link}">')
        out.append(
            f'    <inertial><origin xyz="{" ".join(map(_f, com))}" rpy="0 0 0"/>'
            f'<mass value="{_f(MASS[link])}"/>'
            f'<inertia ixx="{_f(ixx)}" iyy="{_f(iyy)}" izz="{_f(izz)}" '
            f'ixy="0" ixz="0" iyz="0"/></inertial>'
        )
        out.extend(geometry[link])
        out.append("  </link>")
    out.append('  <link name="tool0"/>')
    for i, joint in enumerate(JOINTS):
        if i == 0:
            xyz, rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        else:
            xyz, rpy = (A[i - 1], 0.0, D[i - 1]), (ALPHA[i - 1], 0.0, 0.0)
        out.append(
            f'  <joint name="{joint}" type="revolute">'
            f'<parent link="{LINKS[i]}"/><child link="{LINKS[i + 1]}"/>'
            f'<origin xyz="{" ".join(map(_f, xyz))}" rpy="{" ".join(map(_f, rpy))}"/>'
            f'<axis xyz="0 0 1"/>'
            f'<limit lower="{_f(-POSITION_LIMIT[i])}" upper="{_f(POSITION_LIMIT[i])}" '
            f'effort="{_f(EFFORT_LIMIT[i])}" velocity="{_f(VELOCITY_LIMIT[i])}" '
            f'drake:acceleration="{_f(ACCELERATION_LIMIT[i])}"/>'
            f'<dynamics damping="0.0" friction="0.0"/></joint>'
        )
    out.append(
        f'  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">'
        f'<parent link="wrist_3_link"/><child link="tool0"/>'
        f'<origin xyz="{_f(A[5])} 0 {_f(D[5])}" rpy="{_f(ALPHA[5])} 0 0"/></joint>'
    )
    for i, joint in enumerate(JOINTS):
        out.append(
            f'  <transmission name="{joint}_trans" type="SimpleTransmission">'
            f'<joint name="{joint}"/><actuator name="{joint}_motor">'
            f'<drake:controller_gains p="{_f(KP[i])}" d="{_f(KD[i])}"/>'
            f"</actuator></transmission>"
        )
    out.append("</robot>")
    return "\n".join(out) + "\n"


URDF_PATH = Path(__file__).resolve().parent / "ur10" / "ur10.urdf"

if __name__ == "__main__":
    URDF_PATH.write_text(ur10_urdf())
    print(f"wrote {URDF_PATH}")
