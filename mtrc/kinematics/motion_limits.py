"""Per-joint acceleration and jerk limits of the LWR 4+ and the Shadow hand (the motion
generator's limits beside the URDF's position and velocity limits, ``description.py``).

Units: [rad/s^2], [rad/s^3]. Sources and choices:

- Arm acceleration: the TAMS ``ros_fri`` set-up's limits, 0.3 rad/s^2 for A1 and A2 and
  0.5 rad/s^2 for E1 .. A6 (robot.md 2b, tams_lwr ``lwr_nk_teleop.cpp`` and ``ros_fri.launch``;
  the ROS bridges send the same numbers as ``arm_max_acceleration``). The real arm behind
  ``ros_fri`` runs Reflexxes with them, so commands within them are followed without lag.
- Arm jerk: 10 rad/s^3 for every joint. No public source gives the LWR's jerk limit (FRI
  interpolates joint positions, Reflexxes Type II in ``ros_fri`` has none); 10 rad/s^3 reaches the
  motion acceleration in 0.03-0.05 s and the stop deceleration (below) in at most 0.21 s, far
  below what the KRC itself commands in its own moves.
- Hand acceleration: 10 rad/s^2, jerk 200 rad/s^3 for every joint: chosen, not measured. The
  Shadow hand's position controllers reach their 2 rad/s (fingers) in 0.2 s at this rate, a
  plausible value for its tendon-driven joints, and half the simulated robot's former 20 rad/s^2.
- Stops (``mtrc.robot.axes.AxisSpec.stop_deceleration``): a braking stop decelerates at the
  motion acceleration or at ``max_velocity / 1.5 s``, whichever is higher, so a joint at full
  speed is at rest within 2 s (docs/protocol.md "Stopping"): 1.28 rad/s^2 for A1 and A2, 1.51 for
  E1 .. A4, 2.09 for A5 and A6, the hand's 10 rad/s^2.
"""

from __future__ import annotations

from typing import Final

from mtrc.names import ARM_JOINTS

__all__ = [
    "ARM_MAX_ACCELERATION",
    "ARM_MAX_JERK",
    "HAND_MAX_ACCELERATION",
    "HAND_MAX_JERK",
    "motion_limits",
]

ARM_MAX_ACCELERATION: Final = (0.3, 0.3, 0.5, 0.5, 0.5, 0.5, 0.5)
"""A1 A2 E1 A3 A4 A5 A6 [rad/s^2] (TAMS ``ros_fri``)."""
ARM_MAX_JERK: Final = (10.0,) * 7
"""[rad/s^3] (chosen, see the module docstring)."""
HAND_MAX_ACCELERATION: Final = 10.0
"""Every hand joint [rad/s^2] (chosen)."""
HAND_MAX_JERK: Final = 200.0
"""Every hand joint [rad/s^3] (chosen)."""


def motion_limits(joint: str) -> tuple[float, float]:
    """The joint's (max acceleration [rad/s^2], max jerk [rad/s^3]); every joint that is not an
    arm joint is a hand joint."""
    if joint in ARM_JOINTS:
        i = ARM_JOINTS.index(joint)
        return ARM_MAX_ACCELERATION[i], ARM_MAX_JERK[i]
    return HAND_MAX_ACCELERATION, HAND_MAX_JERK
