"""Closed-form inverse kinematics of the LWR 4+ arm: every flange pose, parametrised by the arm
angle, the answer nearest the seed within the joint limits.

The LWR 4+ is an S-R-S arm (reference robot.md 2; ``description.py``): the axes of A1, A2, E1
(``lwr_arm_0..2_joint``) meet in the *shoulder* ``S``, those of A4, A5, A6 (``lwr_arm_4..6``)
in the *wrist* ``W``, and A3 (``lwr_arm_3_joint``) is the elbow between them. In the arm's base
frame ``B`` (the frame of ``lwr_arm_0_joint`` at zero, z up along A1) the model's kinematics
read, with ``Rz``/``Ry`` rotations about z/y and ``z = (0, 0, 1)``:

    R_03 = Rz(q0) Ry(q1) Rz(q2)                         (shoulder, ZYZ Euler angles)
    R_07 = R_03 Ry(-q3) Rz(q4) Ry(q5) Rz(q6)            (elbow, then wrist, ZYZ)
    p    = S + d_se R_03 z + d_ew R_03 Ry(-q3) z + d_wf R_07 z
    flange rotation = R_07 R_F

with ``d_se`` = 0.40 m (shoulder to elbow), ``d_ew`` = 0.39 m (elbow to wrist), ``d_wf`` =
0.078 m (wrist to flange) and ``R_F`` the flange frame's fixed turn. ``from_model`` reads the
points and lengths off the pinocchio model at zero and checks these equations against
pinocchio's forward kinematics on random configurations (to 1e-9), so a model that does not
have this structure is refused rather than solved wrongly.

Inverse (the standard arm-angle parametrisation of S-R-S arms, Shimizu et al. 2008):

1. The wrist centre ``W = p - d_wf R_07 z``; with ``v = W - S`` the elbow angle follows from
   the law of cosines, ``|v|^2 = d_se^2 + d_ew^2 + 2 d_se d_ew cos q3``: two signs of q3.
2. A reference shoulder rotation ``R0`` (E1 = 0) points the shoulder-to-wrist line along
   ``v``; every shoulder rotation doing so is ``R_03 = Rot(v, psi) R0``: the *arm angle*
   ``psi`` turns the elbow about the shoulder-wrist line (at the straight elbow it turns the
   upper arm about its own axis).
3. For each ``psi``: ZYZ angles of ``R_03`` (two branches, A2 > 0 or < 0) and of the wrist's
   ``R_47 = (R_03 Ry(-q3))^T R_07`` (two branches, A5 sign). With the two elbow signs, eight
   configurations per arm angle. At a singular shoulder or wrist (A2 or A5 at 0) only the sum
   of the outer two angles is fixed; the first keeps the seed's value.

**Choice.** ``solve`` evaluates the eight branches on a grid of ``GRID`` arm angles and on
``FINE`` angles about the seed's own (the ``psi`` whose shoulder rotation is nearest the
seed's), keeps the configurations within the limits and sorts them by their distance to the
seed (sum of squared joint differences): nearest first, so a caller can skip one that
collides. Each rotation entry is linear in ``sin psi`` and ``cos psi`` (Rodrigues), so the
whole grid is one small matrix product and a few array functions. Pure numpy, no random
numbers: the same pose and seed give the same bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from mtrc.kinematics.goals import Array
from mtrc.kinematics.model import RobotModel
from mtrc.names import ARM_JOINTS, FLANGE_LINK

COARSE: Final = 24
"""Arm angles of the first grid over [-pi, pi) (15 deg apart)."""
FINE: Final = 32
"""Arm angles about the seed's own, over +- one spacing of the first grid (0.9 deg apart), on
the seed's sign of the elbow."""
DENSE: Final = 360
"""Arm angles of the second grid (1 deg apart), tried when the first keeps no limits."""
SINGULAR_SINE: Final = 1e-9
"""Below this sine of A2 (or A5), the shoulder (wrist) is singular: only q0 + q2 is fixed."""
REACH_SLACK: Final = 1e-12
"""A cosine of the elbow beyond +-1 by this much still counts as reachable (rounding)."""
LIMIT_SLACK: Final = 1e-12
"""A candidate may exceed a limit by this much [rad] (then clipped)."""
CHECK_CONFIGURATIONS: Final = 16
CHECK_TOLERANCE: Final = 1e-9
"""``from_model`` compares its forward kinematics with pinocchio's on this many random
configurations, to this many metres and radians."""

_Z: Final = np.array([0.0, 0.0, 1.0])


def _rz(a: float) -> Array:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> Array:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _skew(v: Array) -> Array:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _wrap(a: Array) -> Array:
    out: Array = np.arctan2(np.sin(a), np.cos(a))
    return out


@dataclass(frozen=True)
class ArmGeometry:
    """The S-R-S arm's fixed parts, in the base frame ``B`` (see the module docstring).

    Attributes:
        base_rotation, base_position: ``B`` in world (rotation (3, 3), position (3,) [m]).
        shoulder: ``S`` in ``B`` (3,) [m].
        d_se, d_ew, d_wf: shoulder-elbow, elbow-wrist, wrist-flange lengths [m].
        flange_turn: ``R_F``, the flange frame's rotation relative to ``R_07`` (3, 3).
    """

    base_rotation: Array
    base_position: Array
    shoulder: Array
    d_se: float
    d_ew: float
    d_wf: float
    flange_turn: Array

    def forward(self, q: Array) -> tuple[Array, Array]:
        """The flange's world pose (position (3,) [m], rotation (3, 3)) for arm joints ``q``
        (7,) [rad], from the equations of the module docstring."""
        r03 = _rz(q[0]) @ _ry(q[1]) @ _rz(q[2])
        r04 = r03 @ _ry(-q[3])
        r07 = r04 @ _rz(q[4]) @ _ry(q[5]) @ _rz(q[6])
        p = self.shoulder + self.d_se * r03[:, 2] + self.d_ew * r04[:, 2] + self.d_wf * r07[:, 2]
        return (
            self.base_position + self.base_rotation @ p,
            self.base_rotation @ r07 @ self.flange_turn,
        )


class ArmClosedForm:
    """Every arm configuration reaching a flange pose (``solve``), nearest the seed first."""

    def __init__(self, geometry: ArmGeometry) -> None:
        self.geometry = geometry
        spacing = 2.0 * math.pi / COARSE
        self._coarse = _trig(np.linspace(-math.pi, math.pi, COARSE, endpoint=False))
        self._fine = _trig((np.arange(FINE) / FINE - 0.5) * (2.0 * spacing))
        self._dense = _trig(np.linspace(-math.pi, math.pi, DENSE, endpoint=False))

    @classmethod
    def from_model(cls, model: RobotModel) -> ArmClosedForm:
        """The closed form of ``model``'s arm, checked against its forward kinematics.

        Raises:
            ValueError: the model's arm is not the S-R-S structure of the module docstring.
        """
        geometry = _geometry(model)
        _check(model, geometry)
        return cls(geometry)

    def solve(
        self,
        position: Array,
        rotation: Array,
        seed: Array,
        lower: Array,
        upper: Array,
    ) -> tuple[Array, bool]:
        """Arm configurations (k, 7) [rad] putting the flange at ``position`` [m] with
        ``rotation`` (world), and whether they are exact.

        Exact: every configuration within ``lower``/``upper`` (7,) [rad] found on the arm
        angles tried, nearest ``seed`` (7,) first (sum of squared joint differences). If none
        keeps the limits, the one configuration that exceeds them least (summed), clipped into
        them (not exact: a start for a local search). (0, 7) if the pose is out of reach.
        """
        g = self.geometry
        p = g.base_rotation.T @ (np.asarray(position, dtype=np.float64) - g.base_position)
        r07 = g.base_rotation.T @ np.asarray(rotation, dtype=np.float64) @ g.flange_turn.T
        v = p - g.d_wf * r07[:, 2] - g.shoulder
        length = math.sqrt(float(v @ v))
        cosine = (length * length - g.d_se**2 - g.d_ew**2) / (2.0 * g.d_se * g.d_ew)
        if abs(cosine) > 1.0 + REACH_SLACK or length < 1e-12:
            return np.zeros((0, 7)), False
        elbow = math.acos(min(1.0, max(-1.0, cosine)))
        seed = np.asarray(seed, dtype=np.float64)
        arm = _Arm(g, v / length, elbow, r07, seed)
        q = arm.configurations(self._coarse, self._fine)
        inside = _inside(q, lower, upper)
        if not inside.any():
            q = arm.configurations(self._dense, None)
            inside = _inside(q, lower, upper)
        if not inside.any():
            excess = np.maximum(q - upper, 0.0) + np.maximum(lower - q, 0.0)
            least = q[int(np.argmin(excess.sum(axis=1)))]
            return np.minimum(np.maximum(least, lower), upper)[None, :], False
        found = np.minimum(np.maximum(q[inside], lower), upper)
        distance = ((found - seed) ** 2).sum(axis=1)
        out: Array = found[np.argsort(distance, kind="stable")]
        return out, True


def _inside(q: Array, lower: Array, upper: Array) -> npt.NDArray[np.bool_]:
    """Rows of ``q`` within the limits (``LIMIT_SLACK`` allowed)."""
    within = (q >= lower - LIMIT_SLACK) & (q <= upper + LIMIT_SLACK)
    inside: npt.NDArray[np.bool_] = np.all(within, axis=1)
    return inside


def _trig(psi: Array) -> Array:
    """``[sin psi, cos psi, 1]`` per arm angle (n, 3)."""
    return np.stack((np.sin(psi), np.cos(psi), np.ones(psi.size)), axis=1)


class _Arm:
    """One flange pose: configurations as functions of the arm angle, both elbow signs."""

    def __init__(self, g: ArmGeometry, axis: Array, elbow: float, r07: Array, seed: Array) -> None:
        k = _skew(axis)
        k2 = k @ k
        self.seed = seed
        seed_shoulder = _rz(seed[0]) @ _ry(seed[1]) @ _rz(seed[2])
        self.parts = []
        own = seed[3] >= 0.0
        for q3 in (elbow, -elbow) if elbow > 0.0 else (0.0,):
            r0 = _reference_shoulder(g, axis, q3)
            coefficients = _coefficients(r0, k, k2, _ry(-q3), r07)
            angle = _seed_angle(r0, k, k2, seed_shoulder)
            about_seed = _turned(coefficients, angle)
            self.parts.append((q3, coefficients, about_seed, (q3 >= 0.0) == own or q3 == 0.0))

    def configurations(self, grid: Array, fine: Array | None) -> Array:
        """(4 n, 7) configurations [rad] on the arm angles of ``grid`` (``_trig`` rows) and,
        on the seed's sign of the elbow, the offsets ``fine`` from the seed's arm angle."""
        entries, elbows = [], []
        for q3, coefficients, about_seed, own in self.parts:
            block = grid @ coefficients
            if fine is not None and own:
                block = np.concatenate((block, fine @ about_seed))
            entries.append(block)
            elbows.append(np.full(block.shape[0], q3))
        return _configurations(np.concatenate(entries), np.concatenate(elbows), self.seed)


def _turned(coefficients: Array, angle: float) -> Array:
    """``coefficients`` for arm angles measured from ``angle``: ``sin(angle + f) A + cos(angle
    + f) B = sin f (cos angle A - sin angle B) + cos f (sin angle A + cos angle B)``."""
    c, s = math.cos(angle), math.sin(angle)
    a, b = coefficients[0], coefficients[1]
    return np.stack((c * a - s * b, s * a + c * b, coefficients[2]))


_ROWS: Final = np.array([0, 1, 2, 2, 2, 1, 0])
_COLUMNS: Final = np.array([2, 2, 2, 0, 1, 0, 0])
"""The entries of a rotation that its ZYZ angles are read from (``_zyz``): r02, r12, r22,
r20, r21, r10, r00."""


def _reference_shoulder(g: ArmGeometry, axis: Array, q3: float) -> Array:
    """A shoulder rotation with E1 = 0 pointing the shoulder-to-wrist line along ``axis``."""
    local = g.d_se * _Z + g.d_ew * (_ry(-q3) @ _Z)  # S to W in the shoulder's frame
    phi = math.atan2(local[0], local[2])
    horizontal = math.hypot(axis[0], axis[1])
    a = math.atan2(axis[1], axis[0]) if horizontal > 1e-15 else 0.0
    return _rz(a) @ _ry(math.atan2(horizontal, axis[2]) - phi)


def _seed_angle(r0: Array, k: Array, k2: Array, seed_shoulder: Array) -> float:
    """The arm angle whose shoulder rotation ``Rot(psi) r0`` is nearest (Frobenius) the seed's
    ``seed_shoulder``: it maximises ``trace(M Rot(psi)) = const + b sin psi + c (1 - cos
    psi)``, ``M = r0 R_seed^T``, ``b = trace(M K)``, ``c = trace(M K^2)``."""
    m = r0 @ seed_shoulder.T
    return math.atan2(float((m * k.T).sum()), -float((m * k2.T).sum()))


def _coefficients(r0: Array, k: Array, k2: Array, turn: Array, r07: Array) -> Array:
    """(3, 14): the shoulder's and wrist's entries (``_ROWS``, ``_COLUMNS``) as
    ``[sin psi, cos psi, 1] @ this``.

    ``R_03(psi) = sin psi A + cos psi B + C`` with ``A = K r0``, ``B = -K^2 r0``, ``C = (I +
    K^2) r0`` (Rodrigues), and the wrist's ``R_47 = turn^T R_03^T R_07`` is linear in it."""
    k2r0 = k2 @ r0
    parts = np.stack((k @ r0, -k2r0, r0 + k2r0))
    wrist = turn.T @ np.swapaxes(parts, 1, 2) @ r07
    return np.concatenate((parts[:, _ROWS, _COLUMNS], wrist[:, _ROWS, _COLUMNS]), axis=1)


def _configurations(entries: Array, elbow: Array, seed: Array) -> Array:
    """(8 n, 7) configurations [rad] from the rotation entries (n, 14) and elbow angles (n,):
    per row the shoulder branches x wrist branches (A2 >= 0 / < 0, A5 >= 0 / < 0)."""
    n = elbow.size
    shoulder = _zyz(entries[:, :7], float(seed[0]))
    wrist = _zyz(entries[:, 7:], float(seed[4]))
    out = np.empty((n, 2, 2, 7))
    out[..., 0:3] = shoulder[:, :, None, :]
    out[..., 3] = elbow[:, None, None]
    out[..., 4:7] = wrist[:, None, :, :]
    return out.reshape(4 * n, 7)


def _zyz(e: Array, first_seed: float) -> Array:
    """ZYZ angles (n, 2, 3) of rotations given by their entries (n, 7) (``_ROWS``,
    ``_COLUMNS``), both branches (middle angle >= 0, then < 0); where the middle angle's
    sine is below ``SINGULAR_SINE``, the first angle is ``first_seed`` and the third takes
    the rest."""
    r02, r12, r22, r20, r21, r10, r00 = e.T
    sine = np.hypot(r02, r12)
    out = np.empty((e.shape[0], 2, 3))
    out[:, 0, 0] = np.arctan2(r12, r02)
    out[:, 0, 1] = np.arctan2(sine, r22)
    out[:, 0, 2] = np.arctan2(r21, -r20)
    out[:, 1, 0] = out[:, 0, 0] - np.copysign(math.pi, out[:, 0, 0])
    out[:, 1, 1] = -out[:, 0, 1]
    out[:, 1, 2] = out[:, 0, 2] - np.copysign(math.pi, out[:, 0, 2])
    singular = sine < SINGULAR_SINE
    if singular.any():  # only q_first + q_third is fixed: the first keeps the seed's value
        rest = _wrap(np.arctan2(r10[singular], r00[singular]) - first_seed)
        out[singular, :, 0] = first_seed
        out[singular, :, 1] = 0.0
        out[singular, :, 2] = rest[:, None]
    return out


def _geometry(model: RobotModel) -> ArmGeometry:
    """The fixed parts of the arm, read off the model at q = 0."""
    pm = model.pin_model
    pd = pm.createData()
    pin.framesForwardKinematics(pm, pd, np.zeros(pm.nq))
    joints = [pd.oMi[pm.getJointId(name)] for name in ARM_JOINTS]
    base = joints[0]
    flange = pd.oMf[model.frame_id(FLANGE_LINK)]
    rb, tb = np.array(base.rotation), np.array(base.translation)

    def local(point: Array) -> Array:
        out: Array = rb.T @ (np.asarray(point) - tb)
        return out

    shoulder = local(joints[1].translation)
    elbow = local(joints[3].translation)
    wrist = local(joints[5].translation)
    tip = local(flange.translation)
    return ArmGeometry(
        base_rotation=rb,
        base_position=tb,
        shoulder=shoulder,
        d_se=float(np.linalg.norm(elbow - shoulder)),
        d_ew=float(np.linalg.norm(wrist - elbow)),
        d_wf=float(np.linalg.norm(tip - wrist)),
        flange_turn=rb.T @ np.array(flange.rotation),
    )


def _check(model: RobotModel, geometry: ArmGeometry) -> None:
    """Compare ``geometry.forward`` with pinocchio on fixed random configurations."""
    rng = np.random.default_rng(20261217)
    index = [model.index(name) for name in ARM_JOINTS]
    for _ in range(CHECK_CONFIGURATIONS):
        q = np.zeros(model.nq)
        q[index] = rng.uniform(model.lower[index], model.upper[index])
        p_model, r_model = model.frame_pose(q, FLANGE_LINK)
        p, r = geometry.forward(q[index])
        error = max(float(np.abs(p - p_model).max()), float(np.abs(r - r_model).max()))
        if error > CHECK_TOLERANCE:
            raise ValueError(
                "the arm is not the spherical-shoulder / elbow / spherical-wrist structure the "
                f"closed form assumes (its forward kinematics differ by {error:.3g})"
            )
