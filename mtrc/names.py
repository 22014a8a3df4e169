"""The robot's public joint and link names (docs/protocol.md), in the order every list uses.

This leaf module imports nothing of mtrc, so that the wire models (``touch``), the robot model
(``kinematics``) and the axes (``robot``) agree on names without importing each other.
"""

from typing import Final

ARM_JOINTS: Final[tuple[str, ...]] = tuple(f"lwr_arm_{i}_joint" for i in range(7))
"""The LWR 4+ joints A1, A2, E1, A3, A4, A5, A6, base to flange."""

HAND_JOINTS: Final[tuple[str, ...]] = (
    "WRJ2",
    "WRJ1",
    "FFJ4",
    "FFJ3",
    "FFJ2",
    "FFJ1",
    "MFJ4",
    "MFJ3",
    "MFJ2",
    "MFJ1",
    "RFJ4",
    "RFJ3",
    "RFJ2",
    "RFJ1",
    "LFJ5",
    "LFJ4",
    "LFJ3",
    "LFJ2",
    "LFJ1",
    "THJ5",
    "THJ4",
    "THJ3",
    "THJ2",
    "THJ1",
)
"""The Shadow hand's 24 joints, unprefixed, wrist to thumb tip."""

ALL_JOINTS: Final[tuple[str, ...]] = ARM_JOINTS + HAND_JOINTS
"""Arm then hand: the order of every joint list on the wire and in the replay output."""

COUPLED_J1: Final[dict[str, str]] = {
    "FFJ1": "FFJ2",
    "MFJ1": "MFJ2",
    "RFJ1": "RFJ2",
    "LFJ1": "LFJ2",
}
"""Each finger's distal joint J1 and the middle joint J2 it is coupled to (Shadow's J0 tendon)."""

FLANGE_LINK: Final = "lwr_arm_7_link"
PALM_LINK: Final = "palm"
FINGERTIP_LINKS: Final[tuple[str, ...]] = ("thtip", "fftip", "mftip", "rftip", "lftip")
"""Fingertip frames, thumb first: the order in which direct fingertip mapping assigns fingers."""
