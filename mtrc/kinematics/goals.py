"""IK goals: each gives its residual and its Jacobian, so every solver phase shares them.

Two kinds, as in BioIK (seed Table 4.1; BioIK's goal_types.h):

- **Primary** goals (``FrameGoal``: ``PositionGoal``, ``OrientationGoal``, ``PoseGoal``,
  ``DirectionGoal``) act on
  one link's pose in the world frame and decide success: each must be within its tolerance.
- **Secondary** goals (``JointGoal``: ``MinimalDisplacementGoal``, ``AvoidJointLimitsGoal``,
  ``CenterJointsGoal``) act on the joint values and only shape the answer; they never block
  success.

The solver minimises ``1/2 sum_goals |w_g * r_g|^2`` where ``r_g`` is a goal's residual and
``w_g`` its row weights (``block_weights``, one per 3-row block: the goal's weight, times
``ORIENTATION_SCALE`` on rotation rows). Residuals are unweighted; Jacobians are with respect
to the solver's variable vector ``x`` [rad] (the moving joints, a finger's J1 folded into its
J2), computed from the link's ``LOCAL_WORLD_ALIGNED`` 6 x n Jacobian ``J`` (rows: linear
[m/rad], then angular [rad/rad], both in world axes).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Final

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

Array = NDArray[np.float64]

ORIENTATION_SCALE: Final = 0.5
"""Weight of one radian of rotation error against one metre of position error [m/rad]
(BioIK's PoseGoal ``rotation_scale``). It shapes the path, not the answer: each goal must meet
its own tolerances."""


class FrameGoal(ABC):
    """A primary goal on the pose of the frame ``link`` (world frame).

    Attributes:
        link: the frame's name (``palm``, ``fftip``, ... ``lwr_arm_7_link``).
        weight: scales this goal's residual in the cost (> 0).
        position_tolerance: the distance that counts as reached [m] (``inf`` if unused).
        orientation_tolerance: the rotation angle that counts as reached [rad] (``inf`` if
            unused).
        rows: the residual's length.
        blocks: what each 3-row block of the residual measures, ``"position"`` [m] or
            ``"orientation"`` [rad]; a block's length is that error.
    """

    rows: int
    blocks: tuple[str, ...]
    kind: str
    """``position``, ``orientation``, ``pose`` or ``direction`` (``cost.GOAL_KINDS``)."""

    def __init__(
        self, link: str, weight: float, position_tolerance: float, orientation_tolerance: float
    ) -> None:
        self.link = link
        self.weight = float(weight)
        self.position_tolerance = float(position_tolerance)
        self.orientation_tolerance = float(orientation_tolerance)

    @property
    @abstractmethod
    def block_weights(self) -> tuple[float, ...]:
        """The weight of each 3-row block (``weight``, times ``ORIENTATION_SCALE`` on
        orientation blocks)."""

    @abstractmethod
    def residual(self, p: Array, R: Array) -> Array:
        """The unweighted residual (rows,) for the frame at ``p`` [m] with rotation ``R``."""

    @abstractmethod
    def errors(self, r: Array) -> tuple[float, float]:
        """(position error [m], orientation error [rad]) from this goal's residual ``r``."""

    @abstractmethod
    def jacobian(self, R: Array, J: Array) -> Array:
        """d residual / d q (rows, k) for the frame with rotation ``R`` and 6 x k Jacobian ``J``.

        ``J``'s columns may be any set of joints (or variables): the result has the same.
        """


def _rotation_from_quaternion(xyzw: tuple[float, float, float, float]) -> Array:
    x, y, z, w = xyzw
    R: Array = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return np.array(R, dtype=np.float64)


class PositionGoal(FrameGoal):
    """Bring the origin of ``link`` to ``target`` (3,) [m], world frame.

    Residual ``p - target`` [m]; error: its length [m].
    """

    kind = "position"
    rows = 3
    blocks = ("position",)

    def __init__(
        self, link: str, target: tuple[float, float, float], weight: float, tolerance: float
    ) -> None:
        super().__init__(link, weight, tolerance, np.inf)
        self.target: Array = np.array(target, dtype=np.float64)

    @property
    def block_weights(self) -> tuple[float, ...]:
        """``(weight,)``."""
        return (self.weight,)

    def residual(self, p: Array, R: Array) -> Array:
        """``p - target`` [m]."""
        r: Array = p - self.target
        return r

    def errors(self, r: Array) -> tuple[float, float]:
        """(distance [m], 0)."""
        return float(np.sqrt(r @ r)), 0.0

    def jacobian(self, R: Array, J: Array) -> Array:
        """The linear rows of ``J``."""
        return J[:3]


class OrientationGoal(FrameGoal):
    """Turn ``link`` to the rotation of the quaternion ``target`` (``[x, y, z, w]``), world.

    Residual ``log3(R R_target^T)`` (3,) [rad]: the rotation vector, in world axes, that turns
    the target onto the frame; error: its length, the rotation angle [rad].
    """

    kind = "orientation"
    rows = 3
    blocks = ("orientation",)

    def __init__(
        self,
        link: str,
        target: tuple[float, float, float, float],
        weight: float,
        tolerance: float,
    ) -> None:
        super().__init__(link, weight, np.inf, tolerance)
        self.target_rotation = _rotation_from_quaternion(target)
        self._target_t = np.ascontiguousarray(self.target_rotation.T)

    @property
    def block_weights(self) -> tuple[float, ...]:
        """``(weight * ORIENTATION_SCALE,)``."""
        return (self.weight * ORIENTATION_SCALE,)

    def residual(self, p: Array, R: Array) -> Array:
        """``log3(R R_target^T)`` [rad]."""
        r: Array = pin.log3(R @ self._target_t)
        return r

    def errors(self, r: Array) -> tuple[float, float]:
        """(0, rotation angle [rad])."""
        return 0.0, float(np.sqrt(r @ r))

    def jacobian(self, R: Array, J: Array) -> Array:
        """``Jlog3(E)^T J_angular`` with ``E = R R_target^T``.

        A world-frame angular velocity ``w`` turns ``E`` into ``exp(w dt) E``; the derivative
        of ``log3`` under that left perturbation is the inverse left Jacobian of SO(3), which
        is the transpose of pinocchio's ``Jlog3`` (the inverse right Jacobian).
        """
        out: Array = pin.Jlog3(R @ self._target_t).T @ J[3:]
        return out


class PoseGoal(FrameGoal):
    """Both at once: ``link`` at ``position`` [m] and turned to ``orientation`` (world).

    Residual: the position residual (3,) [m] then the orientation residual (3,) [rad].
    """

    kind = "pose"
    rows = 6
    blocks = ("position", "orientation")

    def __init__(
        self,
        link: str,
        position: tuple[float, float, float],
        orientation: tuple[float, float, float, float],
        weight: float,
        position_tolerance: float,
        orientation_tolerance: float,
    ) -> None:
        super().__init__(link, weight, position_tolerance, orientation_tolerance)
        self._position = PositionGoal(link, position, weight, position_tolerance)
        self._orientation = OrientationGoal(link, orientation, weight, orientation_tolerance)

    @property
    def position(self) -> Array:
        """The target position (3,) [m]."""
        return self._position.target

    @property
    def rotation(self) -> Array:
        """The target rotation (3, 3) (world)."""
        return self._orientation.target_rotation

    @property
    def block_weights(self) -> tuple[float, ...]:
        """``(weight, weight * ORIENTATION_SCALE)``."""
        return (self.weight, self.weight * ORIENTATION_SCALE)

    def residual(self, p: Array, R: Array) -> Array:
        """``[p - target, log3(R_target^T R)]``."""
        return np.concatenate((p - self._position.target, self._orientation.residual(p, R)))

    def errors(self, r: Array) -> tuple[float, float]:
        """(distance [m], rotation angle [rad])."""
        return float(np.sqrt(r[:3] @ r[:3])), float(np.sqrt(r[3:] @ r[3:]))

    def jacobian(self, R: Array, J: Array) -> Array:
        """The two goals' Jacobians stacked."""
        return np.concatenate((J[:3], self._orientation.jacobian(R, J)))


class DirectionGoal(FrameGoal):
    """Point the axis ``axis`` of ``link`` (its own frame) along the world ``direction``, within
    ``max_angle`` [rad] (BioIK's DirectionGoal; with ``max_angle`` > 0 its ConeGoal).

    With ``v = R axis`` (world) and the cone of half-angle ``max_angle`` about ``direction``,
    the residual is ``v - c`` (3,): ``c`` is the unit vector of the cone nearest to ``v`` (``v``
    itself inside the cone, so the residual is 0 there). Its length is the chord
    ``2 sin(e / 2)`` of the angle ``e`` by which ``v`` lies outside the cone; the error is ``e``
    [rad], compared with the orientation tolerance. The Jacobian treats ``c`` as fixed (the
    nearest point moves with ``v``, but a Gauss-Newton step towards it is a step into the cone).
    """

    kind = "direction"
    rows = 3
    blocks = ("orientation",)

    def __init__(
        self,
        link: str,
        axis: tuple[float, float, float],
        direction: tuple[float, float, float],
        max_angle: float,
        weight: float,
        tolerance: float,
    ) -> None:
        super().__init__(link, weight, np.inf, tolerance)
        self.axis: Array = _unit(np.array(axis, dtype=np.float64))
        self.direction: Array = _unit(np.array(direction, dtype=np.float64))
        self.max_angle = float(max_angle)
        self._cos = math.cos(self.max_angle)
        self._sin = math.sin(self.max_angle)

    @property
    def block_weights(self) -> tuple[float, ...]:
        """``(weight * ORIENTATION_SCALE,)``."""
        return (self.weight * ORIENTATION_SCALE,)

    def residual(self, p: Array, R: Array) -> Array:
        """``v - c`` with ``v = R axis`` and ``c`` the cone's nearest unit vector."""
        v: Array = R @ self.axis
        d = self.direction
        along = float(v @ d)
        if along >= self._cos:
            return np.zeros(3)  # inside the cone (or on its axis)
        side = v - along * d
        norm = float(np.sqrt(side @ side))
        if norm < 1e-12:  # v = -d: every boundary direction is nearest; take a fixed one
            side = _any_perpendicular(d)
            norm = 1.0
        c = self._cos * d + (self._sin / norm) * side
        r: Array = v - c
        return r

    def errors(self, r: Array) -> tuple[float, float]:
        """(0, angle outside the cone [rad]) from the chord ``|r|``."""
        chord = min(float(np.sqrt(r @ r)), 2.0)
        return 0.0, 2.0 * math.asin(0.5 * chord)

    def jacobian(self, R: Array, J: Array) -> Array:
        """``d v / d q = -[v]_x J_angular`` (a world angular velocity ``w`` moves ``v`` by
        ``w x v``)."""
        x, y, z = (R @ self.axis).tolist()
        skew_t = np.array([[0.0, z, -y], [-z, 0.0, x], [y, -x, 0.0]])  # [v]_x transposed
        out: Array = skew_t @ J[3:]
        return out


def _unit(v: Array) -> Array:
    norm = float(np.sqrt(v @ v))
    if not norm > 1e-9:
        raise ValueError("a direction of (near) zero length cannot be normalised")
    out: Array = v / norm
    return out


def _any_perpendicular(d: Array) -> Array:
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    side = np.cross(d, helper)
    return _unit(side)


class JointGoal(ABC):
    """A secondary goal on the variable vector ``x`` [rad]: residual and diagonal Jacobian.

    Its residual has one entry per variable and depends on that variable only, so its
    Jacobian is the diagonal matrix ``diag(jacobian_diagonal(x))``.
    """

    def __init__(self, weight: float) -> None:
        self.weight = float(weight)

    @abstractmethod
    def residual(self, x: Array) -> Array:
        """The unweighted residual (n,) (dimensionless)."""

    @abstractmethod
    def jacobian_diagonal(self, x: Array) -> Array:
        """d residual_i / d x_i (n,) [1/rad]."""


class MinimalDisplacementGoal(JointGoal):
    """Stay near ``x_seed`` [rad], slow joints weighted more (BioIK MinimalDisplacementGoal).

    Residual ``c * (x - x_seed)`` with ``c_i = (1 / max_velocity_i) / sum_j (1 / max_velocity_j)``
    [1/rad], so the scales sum to 1 as in BioIK.
    """

    def __init__(self, weight: float, x_seed: Array, max_velocity: Array) -> None:
        super().__init__(weight)
        self.x_seed = np.array(x_seed, dtype=np.float64)
        inverse = 1.0 / np.asarray(max_velocity, dtype=np.float64)
        self.scale: Array = inverse / inverse.sum()

    def residual(self, x: Array) -> Array:
        """``c * (x - x_seed)``."""
        r: Array = self.scale * (x - self.x_seed)
        return r

    def jacobian_diagonal(self, x: Array) -> Array:
        """``c``."""
        return self.scale


class CenterJointsGoal(JointGoal):
    """Stay near the middle of each joint's range (BioIK CenterJointsGoal).

    Residual ``(x - mid) / span`` with ``mid = (lower + upper) / 2`` and ``span = upper - lower``.
    """

    def __init__(self, weight: float, lower: Array, upper: Array) -> None:
        super().__init__(weight)
        self.mid: Array = 0.5 * (lower + upper)
        self.inverse_span: Array = 1.0 / np.maximum(upper - lower, 1e-9)

    def residual(self, x: Array) -> Array:
        """``(x - mid) / span``."""
        r: Array = (x - self.mid) * self.inverse_span
        return r

    def jacobian_diagonal(self, x: Array) -> Array:
        """``1 / span``."""
        return self.inverse_span


class AvoidJointLimitsGoal(JointGoal):
    """Keep out of the outer quarter of each joint's range (BioIK AvoidJointLimitsGoal).

    Residual ``max(0, 2 |x - mid| - span / 2) / span``: zero in the middle half of the range,
    rising linearly to 0.5 at a limit.
    """

    def __init__(self, weight: float, lower: Array, upper: Array) -> None:
        super().__init__(weight)
        self.mid: Array = 0.5 * (lower + upper)
        span = np.maximum(upper - lower, 1e-9)
        self.half_band: Array = 0.5 * span
        self.inverse_span: Array = 1.0 / span

    def residual(self, x: Array) -> Array:
        """``max(0, 2 |x - mid| - span / 2) / span``."""
        r: Array = np.maximum(0.0, 2.0 * np.abs(x - self.mid) - self.half_band) * self.inverse_span
        return r

    def jacobian_diagonal(self, x: Array) -> Array:
        """``2 sign(x - mid) / span`` in the outer quarters, else 0."""
        offset = x - self.mid
        outer = 2.0 * np.abs(offset) > self.half_band
        d: Array = np.where(outer, 2.0 * np.sign(offset) * self.inverse_span, 0.0)
        return d
