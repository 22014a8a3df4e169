"""The MuJoCo model of the robot and its scene: the LWR 4+ and Shadow hand from the project's
URDF, position actuators, the J1/J2 tendon coupling, the table plate and the objects.

The robot: MuJoCo's compiler reads ``description.urdf_text()`` (the bytes of
``urdf/lwr_shadow.urdf``). The URDF's collision shapes are primitives (boxes, cylinders,
spheres; no meshes), which MuJoCo collides directly; its visual shapes are dropped. Its masses
and inertias are the URDF's. Links joined by fixed joints are fused (MuJoCo's default for URDF).

Drives (``DRIVES``: the numbers and why): every arm joint and every hand joint but the coupled
J1 has a position actuator, force = kp (command - q) - kv dq/dt, clipped to the joint's force
limit, with kv for critical damping (damping ratio 1 at the home pose's inertia, the other
joints held). Each joint has an armature, the reflected inertia of its motor and gear. The
robot's own controllers carry its weight (KUKA's gravity model with the hand as the load, the
Shadow hand's position loops), modelled by MuJoCo's gravity compensation of every robot body.

The coupled J1/J2 of the four fingers (``mtrc.names.COUPLED_J1``): as on the real hand, one
tendon drive moves J0 = J1 + J2 (its command: the sum of the J1 and J2 targets), and a spring
between the two (``COUPLING_STIFFNESS``) keeps J1 = J2 in free motion; when an object blocks
the middle phalanx, the tendon keeps closing the distal one, so the finger wraps around it.

Contacts: the robot collides with the objects and the plate, not with itself (the IK keeps the
hand off the arm) nor with its own table (the arm stands on it); objects collide with
everything. Friction cones are elliptic with ``impratio`` 10, MuJoCo's advice for grasping.

Sleep: MuJoCo's island sleeping is on: an object at rest (every velocity below
``opt.sleep_tolerance``, MuJoCo's default, for a while) is not simulated until something awake
touches it or its state is set (``scene_reset``); the robot, always driven, never sleeps. The
objects resting on the table cost nothing then; the price is that an object creeping slower
than the tolerance stops (``mtrc bench physics`` and docs/physics.md: the figures).

Scene (``SceneSettings``): the floor, a plate from the robot's table (z = 0.80 m) up to
``table_z``, and
one free body per object resting on it, built from primitives, with its mass spread over its
pieces by volume.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np
import numpy.typing as npt

from mtrc.kinematics import description
from mtrc.names import ALL_JOINTS, ARM_JOINTS, COUPLED_J1
from mtrc.scene_settings import SceneObject, SceneSettings

__all__ = [
    "COUPLING_STIFFNESS",
    "DRIVES",
    "TIMESTEP_S",
    "Drive",
    "PhysicsModel",
    "build_model",
]

FloatArray = npt.NDArray[np.float64]

TIMESTEP_S: Final = 0.002
"""The physics time step [s] (500 Hz): five steps per 100 Hz joint-state sample."""


@dataclass(frozen=True)
class Drive:
    """One joint's drive: stiffness kp [Nm/rad], force limit [Nm], armature [kg m^2]."""

    kp: float
    force: float
    armature: float


_LWR_TORQUE: Final = (176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0)
"""The LWR 4+'s maximum joint torques [Nm] (KUKA's data sheet: A1, A2 176; A3..A5 100; A6, A7
38)."""
_LWR_KP: Final = (4000.0, 4000.0, 2500.0, 2500.0, 1500.0, 800.0, 800.0)
"""Arm stiffness [Nm/rad]: position control as stiff as the LWR's own (its joint impedance
mode goes up to 5000 Nm/rad), so the arm tracks within a few milliradians."""
_LWR_ARMATURE: Final = (0.4, 0.4, 0.2, 0.2, 0.1, 0.05, 0.05)
"""Reflected rotor inertia [kg m^2]: ~1e-5 kg m^2 rotors behind 1:160 harmonic drives (A1, A2
larger motors); an assumption of the right order, not a measured value."""

DRIVES: Final[dict[str, Drive]] = {
    **{
        joint: Drive(kp, force, armature)
        for joint, kp, force, armature in zip(
            ARM_JOINTS, _LWR_KP, _LWR_TORQUE, _LWR_ARMATURE, strict=True
        )
    },
    "WRJ2": Drive(30.0, 5.0, 0.005),
    "WRJ1": Drive(30.0, 5.0, 0.005),
    **{
        joint: Drive(20.0, 1.0, 0.001)
        for joint in ALL_JOINTS
        if joint[:2] in ("FF", "MF", "RF", "LF", "TH") and joint not in COUPLED_J1
    },
}
"""Per joint (the coupled J1s have none: their J2's drive is the J0 tendon). The hand: the
Shadow hand's tendon drives give a fingertip about 10 N, 1 Nm at a finger's base (0.1 m) and
5 Nm at the wrist; kp 20 Nm/rad reaches that force at 0.05 rad (3 degrees) of error, as the
hand's position loops hold a posture firmly but give way on contact; armature 0.001 kg m^2
(motor and tendon), which also keeps the light phalanges' dynamics slow enough for the 2 ms
step."""

COUPLING_STIFFNESS: Final = 2.0
"""The J1-J2 coupling spring [Nm/rad]: stiff enough that a free finger's J1 follows its J2
within a degree, soft enough that a blocked middle phalanx lets the distal one close on."""

COUPLING_DAMPING: Final = 0.04
"""The coupling's damping [Nm s/rad]: about critical for the J1-J2 difference."""

COUPLING_ARMATURE: Final = 0.0005
"""The coupled J1's armature [kg m^2] (its share of the tendon's inertia)."""

ROBOT_FRICTION: Final = 1.0
"""Sliding friction of the robot's surfaces (the hand's rubber-like skin)."""
TABLE_FRICTION: Final = 0.4
"""Sliding friction of the plate (varnished wood)."""
_TABLE_RGBA: Final = (0.62, 0.5, 0.36, 1.0)

_ROBOT_BITS: Final = 2
_OBJECT_BITS: Final = 1
"""Contact bits: robot geoms are contype 2, conaffinity 0 (never with each other); objects are
contype 1, conaffinity 3 (with the robot and each other); the plate is contype 1, conaffinity 2
(with objects and the robot); the robot's table is contype 1, conaffinity 0 (objects only)."""

MUG_PIECES: Final = 12
"""Wall pieces of a mug."""


@dataclass(frozen=True)
class PhysicsModel:
    """A compiled model and where its parts are.

    Attributes:
        model: the MuJoCo model (read-only once built).
        joints: mtrc's joint names, in ``ALL_JOINTS`` order.
        qpos: each joint's address in ``qpos`` (same order).
        actuators: joint name -> actuator index (the coupled J2s: their J0 tendon's).
        objects: the scene's objects, in order.
        object_qpos: each object's free joint address in ``qpos`` (x y z, then w x y z).
        object_qvel: each object's free joint address in ``qvel``.
        object_start: each object's starting qpos (7 numbers).
    """

    model: mujoco.MjModel
    joints: tuple[str, ...]
    qpos: tuple[int, ...]
    actuators: dict[str, int]
    objects: tuple[SceneObject, ...]
    object_qpos: tuple[int, ...]
    object_qvel: tuple[int, ...]
    object_start: tuple[tuple[float, ...], ...]


def build_model(scene: SceneSettings, timestep: float = TIMESTEP_S) -> PhysicsModel:
    """Compile the robot and ``scene`` (module docstring)."""
    spec = mujoco.MjSpec.from_string(description.urdf_text())
    spec.compiler.boundmass = 1e-4
    spec.compiler.boundinertia = 1e-8
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    _robot_contacts(spec)
    _drives(spec)
    _plate(spec, scene)
    starts = [_add_object(spec, obj, scene.table_z) for obj in scene.objects]
    model = spec.compile()
    _critically_damped(model, description.HOME_POSE)
    joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ALL_JOINTS]
    actuators = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i): i for i in range(model.nu)
    }
    free = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{o.name}_free") for o in scene.objects
    ]
    return PhysicsModel(
        model=model,
        joints=ALL_JOINTS,
        qpos=tuple(int(model.jnt_qposadr[j]) for j in joint_ids),
        actuators={name: index for name, index in actuators.items() if name in ALL_JOINTS},
        objects=tuple(scene.objects),
        object_qpos=tuple(int(model.jnt_qposadr[j]) for j in free),
        object_qvel=tuple(int(model.jnt_dofadr[j]) for j in free),
        object_start=tuple(starts),
    )


def _robot_contacts(spec: mujoco.MjSpec) -> None:
    """The URDF's geoms: the robot's collide with objects and the plate, the world's (the
    robot's table, base plate and base) with objects only; robot bodies carry their weight."""
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for geom in spec.geoms:
        on_world = geom.parent.name == "world"
        geom.contype = _OBJECT_BITS if on_world else _ROBOT_BITS
        geom.conaffinity = 0
        geom.friction = [ROBOT_FRICTION, 0.005, 0.0001]


def _drives(spec: mujoco.MjSpec) -> None:
    """Position actuators (``DRIVES``) and the J0 tendons of the coupled fingers."""
    for joint_name, drive in DRIVES.items():
        joint = spec.joint(joint_name)
        joint.armature = drive.armature
        if joint_name in COUPLED_J1.values():
            continue  # driven through its finger's J0 tendon below
        _position_actuator(spec, joint_name, drive, mujoco.mjtTrn.mjTRN_JOINT, joint_name)
    for j1, j2 in COUPLED_J1.items():
        spec.joint(j1).armature = COUPLING_ARMATURE
        j0 = spec.add_tendon(name=f"{j2[:2]}J0")
        j0.wrap_joint(j1, 1.0)
        j0.wrap_joint(j2, 1.0)
        _position_actuator(spec, j2, DRIVES[j2], mujoco.mjtTrn.mjTRN_TENDON, j0.name)
        coupling = spec.add_tendon(name=f"{j2[:2]}J12")
        coupling.wrap_joint(j2, 1.0)
        coupling.wrap_joint(j1, -1.0)
        coupling.stiffness = [COUPLING_STIFFNESS, 0.0, 0.0]
        coupling.springlength = [0.0, 0.0]
        coupling.damping = [COUPLING_DAMPING, 0.0, 0.0]


def _position_actuator(
    spec: mujoco.MjSpec, name: str, drive: Drive, transmission: mujoco.mjtTrn, target: str
) -> None:
    actuator = spec.add_actuator(name=name, target=target, trntype=transmission)
    actuator.set_to_position(kp=drive.kp)  # kv: _critically_damped
    actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.forcerange = [-drive.force, drive.force]


def _critically_damped(model: mujoco.MjModel, pose: dict[str, float]) -> None:
    """Set every position actuator's kv for damping ratio 1 at ``pose`` [rad]:
    kv = 2 sqrt(kp m), m = g M g^T the inertia its transmission moves there (g its moment
    arms, M the joint-space inertia with the armatures), as the other joints are held by their
    own drives; so a joint settles on its command without overshoot."""
    data = mujoco.MjData(model)
    for joint, value in pose.items():
        address = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)]
        data.qpos[address] = value
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    moments = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(
        moments, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind
    )
    for i in range(model.nu):
        mass = float(moments[i] @ inertia @ moments[i])
        kp = float(model.actuator_gainprm[i, 0])
        model.actuator_biasprm[i, 2] = -2.0 * math.sqrt(kp * mass)


def _plate(spec: mujoco.MjSpec, scene: SceneSettings) -> None:
    """The table top the objects stand on: a box from the robot's table up to ``table_z``;
    and the floor (z = 0), where a fallen object comes to rest."""
    spec.worldbody.add_geom(
        name="scene_floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 1.0],
        contype=_OBJECT_BITS,
        conaffinity=0,
        friction=[TABLE_FRICTION, 0.005, 0.0001],
    )
    bottom = description.TABLE_TOP_Z
    half = [
        (scene.table_x[1] - scene.table_x[0]) / 2.0,
        (scene.table_y[1] - scene.table_y[0]) / 2.0,
        max((scene.table_z - bottom) / 2.0, 0.005),
    ]
    spec.worldbody.add_geom(
        name="scene_table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=half,
        pos=[
            (scene.table_x[0] + scene.table_x[1]) / 2.0,
            (scene.table_y[0] + scene.table_y[1]) / 2.0,
            scene.table_z - half[2],
        ],
        contype=_OBJECT_BITS,
        conaffinity=_ROBOT_BITS,
        friction=[TABLE_FRICTION, 0.005, 0.0001],
        rgba=list(_TABLE_RGBA),
    )


@dataclass(frozen=True)
class Piece:
    """One primitive of an object, in the object's frame [m]: MuJoCo geom type, size (its
    half-sizes / radius, half-length), position, quaternion ``wxyz``, volume [m^3]."""

    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    volume: float


_IDENTITY: Final = (1.0, 0.0, 0.0, 0.0)
_LYING: Final = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)
"""Turns a cylinder's axis from z to x."""


def object_pieces(obj: SceneObject) -> tuple[Piece, ...]:
    """The primitives ``obj`` is made of, in its own frame (centred, z up); also what the 3D
    view draws."""
    s = obj.size
    if obj.shape == "box":
        half = (s[0] / 2, s[1] / 2, s[2] / 2)
        return (Piece("box", half, (0.0, 0.0, 0.0), _IDENTITY, s[0] * s[1] * s[2]),)
    if obj.shape == "sphere":
        return (Piece("sphere", (s[0],), (0.0, 0.0, 0.0), _IDENTITY, 4 / 3 * math.pi * s[0] ** 3),)
    if obj.shape == "cylinder":
        radius, length = s
        quat = _LYING if obj.lying else _IDENTITY
        volume = math.pi * radius**2 * length
        return (Piece("cylinder", (radius, length / 2), (0.0, 0.0, 0.0), quat, volume),)
    return _mug(*s)


def _mug(radius: float, height: float, wall: float) -> tuple[Piece, ...]:
    """A mug: a bottom disc, ``MUG_PIECES`` wall boxes around it, a handle on +x."""
    pieces = [
        Piece(
            "cylinder",
            (radius, wall / 2),
            (0.0, 0.0, -height / 2 + wall / 2),
            _IDENTITY,
            math.pi * radius**2 * wall,
        )
    ]
    middle = radius - wall / 2
    chord = 2 * middle * math.tan(math.pi / MUG_PIECES) + wall  # pieces overlap at the seams
    wall_h = (height - wall) / 2
    for k in range(MUG_PIECES):
        angle = 2 * math.pi * k / MUG_PIECES
        quat = (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))
        pos = (middle * math.cos(angle), middle * math.sin(angle), wall / 2)
        pieces.append(
            Piece("box", (wall / 2, chord / 2, wall_h), pos, quat, wall * chord * 2 * wall_h)
        )
    reach = 0.3 * height
    handle = (wall, wall, 0.35 * height)
    pieces.append(
        Piece("box", handle, (radius + reach, 0.0, 0.0), _IDENTITY, 8 * wall * wall * handle[2])
    )
    for z in (-handle[2], handle[2]):
        arm = (reach / 2 + wall / 2, wall, wall)
        pieces.append(
            Piece("box", arm, (radius + reach / 2, 0.0, z), _IDENTITY, 8 * math.prod(arm))
        )
    return tuple(pieces)


_GEOM_TYPES: Final = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


def object_start(obj: SceneObject, table_z: float) -> tuple[float, ...]:
    """The free joint's starting qpos: resting on the table at its position and yaw,
    (x, y, z [m], w, x, y, z)."""
    x, y = obj.position
    half = obj.yaw / 2
    return (x, y, table_z + obj.half_height, math.cos(half), 0.0, 0.0, math.sin(half))


def _add_object(spec: mujoco.MjSpec, obj: SceneObject, table_z: float) -> tuple[float, ...]:
    """One free body of primitives; returns its starting qpos."""
    start = object_start(obj, table_z)
    body = spec.worldbody.add_body(name=obj.name, pos=list(start[:3]), quat=list(start[3:]))
    body.add_freejoint(name=f"{obj.name}_free")
    pieces = object_pieces(obj)
    total = sum(p.volume for p in pieces)
    friction = [obj.friction, 0.005, 0.0001]
    for i, piece in enumerate(pieces):
        size = list(piece.size) + [0.0] * (3 - len(piece.size))
        body.add_geom(
            name=f"{obj.name}_{i}",
            type=_GEOM_TYPES[piece.kind],
            size=size,
            pos=list(piece.pos),
            quat=list(piece.quat),
            mass=obj.mass * piece.volume / total,
            friction=friction,
            condim=6 if obj.shape == "sphere" else 3,
            contype=_OBJECT_BITS,
            conaffinity=_OBJECT_BITS | _ROBOT_BITS,
            rgba=[*obj.color, 1.0],
        )
    return start
