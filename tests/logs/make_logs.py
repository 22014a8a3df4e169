"""Write the golden touch logs of tests/logs/ and their replay outputs.

    .venv/bin/python tests/logs/make_logs.py          # logs and goldens
    .venv/bin/python tests/logs/make_logs.py --check  # replay and compare, write nothing

Each scenario below synthesises one session as a live server would have recorded it
(docs/protocol.md "Touch log"): a header line, then client messages with the page's time ``t``
[ms] and the server's receive time ``rt`` [ms] (a few ms later, with a small deterministic
jitter), pointer frames at 60-120 Hz while fingers move, heartbeats every 50 ms while the
interlock is held. The goldens ``NAME.replay.jsonl`` are the output of ``mtrc replay NAME.jsonl
--config replay.toml`` (synthetic synergy data, ``synergies/``, written by
``synthetic_synergies.py``), or with ``--config NAME.toml`` where that file exists (its header
line names it as ``config``).
``malformed.jsonl`` has no golden: replaying it must fail naming its line 4.
The bottle grasp's golden also gives ``mtrc bench physics`` its grasp session: its joint
commands are written to the package file ``mtrc/bench/grasp_bottle_commands.json`` (and
compared with it by ``--check``).
"""

from __future__ import annotations

import io
import json
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
CONFIG = HERE / "replay.toml"
HEARTBEAT_MS = 50.0

SEED_TABLET = {"width": 2048, "height": 1536, "px_per_mm": 264 / 25.4, "dpr": 1}
"""The seed's tablet: 2048 x 1536 px at 264 dpi."""
ANDROID = {"width": 1280, "height": 800, "px_per_mm": 6.3, "dpr": 1.5}
"""A 10-inch Android tablet in CSS pixels."""
IPAD = {"width": 1024, "height": 768, "px_per_mm": 132 / 25.4, "dpr": 2}
"""An iPad in CSS pixels (2048 x 1536 device pixels at dpr 2)."""

Point = tuple[float, float]


@dataclass
class Session:
    """A session being written: messages in arrival order, with heartbeats filled in."""

    geometry: dict[str, float]
    with_rt: bool = True
    config: str | None = None
    t: float = 1000.0
    lines: list[dict[str, Any]] = field(default_factory=list)
    engaged: bool = False
    beating: bool = True
    next_beat: float = 0.0
    _count: int = 0
    _last_rt: float = 0.0

    def __post_init__(self) -> None:
        header: dict[str, Any] = {"type": "log", "v": 1, "generator": "tests/logs/make_logs.py"}
        if self.config is not None:
            header["config"] = self.config
        self.lines.append(header)
        self.send("hello", v=1, client_id="golden-log", **self.geometry)

    # -- low level -----------------------------------------------------------------------------

    def _emit(self, obj: dict[str, Any]) -> None:
        self._count += 1
        if self.with_rt:
            jitter = (self._count * 7 % 5) * 0.4
            rt = max(self._last_rt + 0.1, self.t + 3.0 + jitter)
            self._last_rt = rt
            obj["rt"] = round(rt, 3)
        self.lines.append(obj)

    def _beats_until(self, t: float) -> None:
        while self.engaged and self.beating and self.next_beat <= t:
            saved = self.t
            self.t = self.next_beat
            self._emit({"type": "heartbeat", "t": round(self.t, 3)})
            self.t = saved
            self.next_beat += HEARTBEAT_MS

    def at(self, t: float) -> Session:
        """Move the page's clock to ``t`` [ms], sending the heartbeats due on the way."""
        self._beats_until(t)
        self.t = t
        return self

    def wait(self, ms: float) -> Session:
        """Let ``ms`` pass (heartbeats go on while engaged)."""
        return self.at(self.t + ms)

    def send(self, kind: str, **fields: Any) -> Session:
        """One message at the current time."""
        self._beats_until(self.t)
        self._emit({"type": kind, "t": round(self.t, 3), **fields})
        return self

    def invalid(self, raw: dict[str, Any], error: str) -> Session:
        """A frame the live server refused at validation, as it logs it."""
        self._beats_until(self.t)
        rt = max(self._last_rt + 0.1, self.t + 3.0)
        self._last_rt = rt
        self.lines.append(
            {"type": "invalid", "t": round(rt, 3), "raw": json.dumps(raw), "error": error}
        )
        return self

    # -- high level ----------------------------------------------------------------------------

    def interlock(self, engaged: bool) -> Session:
        self.send("interlock", engaged=engaged)
        self.engaged = engaged
        self.next_beat = self.t + HEARTBEAT_MS
        return self

    def pointers(self, events: Iterable[tuple[int, str, float, float]]) -> Session:
        """One pointers frame: (id, phase, x, y) per event."""
        return self.send(
            "pointers",
            events=[
                {"id": i, "phase": phase, "x": round(x, 2), "y": round(y, 2)}
                for i, phase, x, y in events
            ],
        )

    def down(self, pointers: dict[int, Point]) -> Session:
        return self.pointers((i, "down", x, y) for i, (x, y) in pointers.items())

    def up(self, ids: Iterable[int]) -> Session:
        return self.pointers((i, "up", 0.0, 0.0) for i in ids)

    def move(
        self,
        path: Callable[[float], dict[int, Point]],
        duration_ms: float,
        rate_hz: float = 90.0,
    ) -> Session:
        """Pointer move frames at ``rate_hz`` for ``duration_ms``; ``path(s)`` gives every
        moving pointer's position at s in (0, 1]."""
        frames = max(1, round(duration_ms * rate_hz / 1000.0))
        start = self.t
        for k in range(1, frames + 1):
            self.at(start + duration_ms * k / frames)
            s = k / frames
            self.pointers((i, "move", x, y) for i, (x, y) in path(s).items())
        return self

    def text(self) -> str:
        return "".join(json.dumps(line, separators=(",", ":")) + "\n" for line in self.lines)


def lerp(a: Point, b: Point, s: float) -> Point:
    """The point a fraction ``s`` of the way from ``a`` to ``b`` [px]."""
    return (a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s)


def rotated(points: dict[int, Point], angle: float) -> dict[int, Point]:
    """``points`` turned by ``angle`` [rad] (clockwise on screen) about their centre."""
    cx = sum(p[0] for p in points.values()) / len(points)
    cy = sum(p[1] for p in points.values()) / len(points)
    c, s = math.cos(angle), math.sin(angle)
    return {
        i: (cx + c * (x - cx) - s * (y - cy), cy + s * (x - cx) + c * (y - cy))
        for i, (x, y) in points.items()
    }


def shifted(points: dict[int, Point], dx: float, dy: float) -> dict[int, Point]:
    return {i: (x + dx, y + dy) for i, (x, y) in points.items()}


def spread(points: dict[int, Point], factor: float) -> dict[int, Point]:
    """``points`` moved away from (or towards) their centre by ``factor``."""
    cx = sum(p[0] for p in points.values()) / len(points)
    cy = sum(p[1] for p in points.values()) / len(points)
    return {i: (cx + (x - cx) * factor, cy + (y - cy) * factor) for i, (x, y) in points.items()}


# --------------------------------------------------------------------------------------------
# Scenarios


def pinch_absolute() -> Session:
    """Absolute synergy: a two-finger gesture settles, pinches (the hand closes), spreads
    (it opens); the amplitude presets; a ``control`` message (ignored by the Runtime)."""
    s = Session(SEED_TABLET)
    s.wait(15).send("control", take=True).wait(15).send("mode", mode="synergy_absolute")
    s.wait(20).send("synergy", name="g1").wait(40).interlock(True)
    wide = {1: (650.0, 950.0), 2: (1400.0, 450.0)}
    s.wait(60).down(wide).wait(400)
    narrow = spread(wide, 0.35)
    s.move(lambda u: {i: lerp(wide[i], narrow[i], u) for i in wide}, 800)
    s.wait(300)
    open_ = spread(wide, 1.2)
    s.move(lambda u: {i: lerp(narrow[i], open_[i], u) for i in wide}, 600, rate_hz=60)
    s.wait(200).up([1, 2]).wait(100).send("amplitudes", preset="max").wait(300)
    s.send("amplitudes", preset="zero").wait(300).interlock(False).wait(50)
    return s


def rotate_relative() -> Session:
    """Relative synergy on another screen, logged without ``rt``: a two-finger gesture turns
    clockwise (alpha3 up) and moves right (alpha2 up)."""
    s = Session(ANDROID, with_rt=False)
    s.wait(20).send("mode", mode="synergy_relative").wait(20).send("synergy", name="g2")
    s.wait(30).interlock(True).wait(50)
    start = {7: (500.0, 450.0), 8: (780.0, 350.0)}
    s.down(start).wait(350)
    turned = rotated(start, math.radians(60))
    s.move(lambda u: rotated(start, math.radians(60) * u), 900, rate_hz=120)
    s.wait(150)
    s.move(lambda u: shifted(turned, 220 * u, 0.0), 700, rate_hz=120)
    s.wait(150).up([7, 8]).wait(100).interlock(False).wait(50)
    return s


def arm_gesture() -> Session:
    """Three-finger gesture in the absolute synergy mode: the palm target follows (x from the
    gesture's x, z from its height on screen, y from its size), the arm approaches it in legs."""
    s = Session(SEED_TABLET)
    s.wait(20).send("mode", mode="synergy_absolute").wait(30).interlock(True).wait(50)
    tri = {1: (900.0, 900.0), 2: (1100.0, 600.0), 3: (1250.0, 850.0)}
    s.down(tri).wait(1400)
    s.move(lambda u: shifted(tri, 250 * u, -150 * u), 900, rate_hz=90)
    s.wait(16000).up([1, 2, 3]).wait(100).interlock(False).wait(50)
    return s


def count_changes() -> Session:
    """Pointer count changes 1 -> 2 -> 3 -> 2: every change locks the gesture for the settle
    time; only unlocked two-finger snapshots set amplitudes."""
    s = Session(SEED_TABLET)
    s.wait(20).send("mode", mode="synergy_absolute").wait(30).interlock(True).wait(50)
    s.down({4: (800.0, 700.0)}).wait(200)
    s.down({5: (1300.0, 800.0)})
    pair = {4: (800.0, 700.0), 5: (1300.0, 800.0)}
    s.move(lambda u: spread(pair, 1.0 - 0.3 * u), 150)  # locked: no amplitude change
    s.wait(250)
    pair = spread(pair, 0.7)
    s.move(lambda u: spread(pair, 1.0 + 0.4 * u), 200)  # unlocked: alpha1 follows
    pair = spread(pair, 1.4)
    s.wait(100).down({6: (1050.0, 450.0)}).wait(400)
    s.up([6]).wait(400)
    s.move(lambda u: shifted(pair, -200 * u, 0.0), 250)
    s.wait(100).up([4, 5]).wait(100).interlock(False).wait(50)
    return s


def fingertips_lift_return() -> Session:
    """Direct fingertip mapping: thumb, first and middle finger touch down in turn; the thumb
    lifts (not present, still requested) and comes back (present again); the middle finger,
    the last present one, lifts and is removed."""
    s = Session(IPAD)
    s.wait(20).send("mode", mode="fingertips").wait(30).interlock(True).wait(50)
    thumb, first, middle = (210.0, 520.0), (310.0, 160.0), (415.0, 130.0)
    s.down({1: thumb}).wait(30).down({2: first}).wait(30).down({3: middle}).wait(200)
    hand = {1: thumb, 2: first, 3: middle}
    s.move(lambda u: shifted(hand, 40 * u, 25 * u), 500, rate_hz=60)
    hand = shifted(hand, 40, 25)
    s.wait(300).up([1]).wait(100)
    rest = {2: hand[2], 3: hand[3]}
    s.move(lambda u: shifted(rest, -20 * u, 0.0), 300, rate_hz=60)
    rest = shifted(rest, -20, 0.0)
    s.wait(300).down({9: (hand[1][0] + 12.0, hand[1][1] - 9.0)}).wait(300)
    back = {9: (hand[1][0] + 12.0, hand[1][1] - 9.0), **rest}
    s.move(lambda u: shifted(back, 0.0, -30 * u), 400, rate_hz=60)
    s.wait(200).up([3]).wait(400).up([2, 9]).wait(200).interlock(False).wait(50)
    return s


def interlock_release() -> Session:
    """The interlock is released in the middle of a pinch: the hand brakes to rest (targets :=
    where it comes to rest) and stays there while the fingers go on; engaging again resumes
    nothing until the gesture moves."""
    s = Session(ANDROID)
    s.wait(20).send("mode", mode="synergy_absolute").wait(20).send("synergy", name="g3")
    s.wait(20).interlock(True).wait(50)
    wide = {1: (380.0, 520.0), 2: (860.0, 300.0)}
    s.down(wide).wait(350)
    narrow = spread(wide, 0.4)
    half = spread(wide, 0.7)
    s.move(lambda u: {i: lerp(wide[i], half[i], u) for i in wide}, 400)
    s.interlock(False)
    s.move(lambda u: {i: lerp(half[i], narrow[i], u) for i in wide}, 400)
    s.wait(300).interlock(True).wait(300)
    s.move(lambda u: {i: lerp(narrow[i], half[i], u) for i in wide}, 300)
    s.wait(100).up([1, 2]).wait(100).interlock(False).wait(50)
    return s


def heartbeat_loss() -> Session:
    """The page's heartbeats stop while a gesture goes on: 250 ms after the last one the robot
    stops and the interlock reads false."""
    s = Session(SEED_TABLET)
    s.wait(20).send("mode", mode="synergy_absolute").wait(30).interlock(True).wait(50)
    wide = {1: (700.0, 900.0), 2: (1350.0, 500.0)}
    s.down(wide).wait(350)
    narrow = spread(wide, 0.4)
    s.move(lambda u: {i: lerp(wide[i], spread(wide, 0.8)[i], u) for i in wide}, 300)
    s.beating = False
    s.move(lambda u: {i: lerp(spread(wide, 0.8)[i], narrow[i], u) for i in wide}, 700)
    s.wait(100).up([1, 2]).wait(100)
    return s


def stop_axes() -> Session:
    """Axis screen: constant-speed moves of a finger joint and an arm joint, ``stop`` (a braking
    stop), a zero velocity, and a move refused while the interlock is released."""
    s = Session(IPAD)
    s.wait(20).send("mode", mode="axes").wait(30)
    s.send("axis", joint="FFJ3", velocity=0.8).wait(100)  # refused: interlock released
    s.interlock(True).wait(50)
    s.send("axis", joint="FFJ3", velocity=0.8).wait(300)
    s.send("axis", joint="lwr_arm_0_joint", velocity=-0.2).wait(400)
    s.send("stop").wait(300)
    s.send("axis", joint="MFJ3", velocity=0.5).wait(250)
    s.send("axis", joint="MFJ3", velocity=0.0).wait(300)
    s.interlock(False).wait(50)
    return s


def all_zero() -> Session:
    """All axes to zero: refused while the interlock is released, a frame without ``confirm``
    that the server refused at validation (logged as ``invalid``), then confirmed."""
    s = Session(SEED_TABLET)
    s.wait(20).send("mode", mode="axes").wait(30)
    s.send("all_zero", confirm=True).wait(100)  # refused: interlock released
    s.interlock(True).wait(100)
    s.invalid(
        {"type": "all_zero", "t": round(s.t, 3)},
        "all_zero.confirm: is required but missing",
    ).wait(200)
    s.send("all_zero", confirm=True).wait(6000)
    s.interlock(False).wait(50)
    return s


def arm_teleop() -> Session:
    """Arm tele-op: 1 cm steps in x, y and z move the palm target, ``home`` sends it to
    (0, y_min, z_max); a step while the interlock is released is refused."""
    s = Session(ANDROID)
    s.wait(20).send("mode", mode="arm").wait(30).interlock(True).wait(50)
    for step in ([0.01, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, -0.01], [0, 0, -0.01]):
        s.send("arm", step=step).wait(1500)
    s.send("arm", home=True).wait(4000)
    s.interlock(False).wait(50).send("arm", step=[0, 0.01, 0]).wait(100)
    return s


def plane_fingertips() -> Session:
    """Fingertip plane moves: the fingertips' goals follow the plane; a move beyond what keeps
    the palm in the safe box is clipped."""
    s = Session(IPAD)
    s.wait(20).send("mode", mode="fingertips").wait(30).interlock(True).wait(50)
    s.down({1: (300.0, 450.0)}).wait(30).down({2: (380.0, 150.0)}).wait(600)
    s.send("plane", offset=[0, 0, 0.02]).wait(400)
    s.send("plane", offset=[-0.01, -0.02, 0]).wait(400)
    s.send("plane", offset=[0, 0.5, 0]).wait(400)
    s.up([1, 2]).wait(100).interlock(False).wait(50)
    return s


def speed_scale() -> Session:
    """The live speed scale under a ceiling of 0.8 (``speed_scale.toml``): a finger joint's
    constant-speed move at 0.8 of its maximum brakes to rest when the scale drops to 0.2, below
    its speed (docs/protocol.md "Stopping"); 0.9, above the ceiling, is refused and changes nothing;
    the next move goes at 0.2 of the maximum; back at 0.8, All Zero's arm move first speeds up
    beyond 0.2 and then brakes to rest when the scale is lowered again; with the interlock
    released a new scale moves nothing."""
    s = Session(ANDROID, config="speed_scale.toml")
    s.wait(20).send("mode", mode="axes").wait(30).interlock(True).wait(50)
    s.send("axis", joint="FFJ3", velocity=10.0).wait(400)  # v_max * 0.8
    s.send("speed_scale", value=0.2).wait(400)  # below the joint's speed: a stop
    s.send("speed_scale", value=0.9).wait(200)  # refused: above the ceiling
    s.send("axis", joint="FFJ3", velocity=-10.0).wait(500)  # -v_max * 0.2
    s.send("axis", joint="FFJ3", velocity=0.0).wait(200)
    s.send("speed_scale", value=0.8).wait(50).send("all_zero", confirm=True).wait(3000)
    s.send("speed_scale", value=0.2).wait(1500)  # below the arm's speed by now: a stop
    s.interlock(False).wait(50).send("speed_scale", value=0.1).wait(50)
    return s


def physics_reset() -> Session:
    """On the physics backend (``physics_reset.toml``): the palm goes down 5 cm in 1 cm
    tele-op steps above the objects, the scene is reset (the objects stay where they rest),
    the palm goes home; the records carry the objects' poses (``scene``)."""
    s = Session(ANDROID, config="physics_reset.toml")
    s.wait(20).send("mode", mode="arm").wait(30).interlock(True).wait(50)
    for _ in range(5):
        s.send("arm", step=[0, 0, -0.01]).wait(250)
    s.wait(2500).send("scene_reset").wait(300)  # the jerk-limited arm arrives meanwhile
    s.send("arm", home=True).wait(4000)
    s.interlock(False).wait(50).send("scene_reset").wait(50)
    return s


def _grasp(config: str, over: list[list[float]], synergy: str) -> Session:
    """On the physics backend with the real synergies: 1 cm tele-op steps ``over`` (x, y at
    the safe box's top), then 12 down to z = 1.05 m; ``synergy`` at full amplitudes closes the
    hand; 12 steps up to z = 1.17 m lift the object, and the hand holds it for 2.5 s."""
    s = Session(ANDROID, config=config)
    s.wait(20).send("mode", mode="arm").wait(30).interlock(True).wait(50)
    for step in [*over, *[[0.0, 0.0, -0.01]] * 12]:
        s.send("arm", step=step).wait(120)
    s.wait(9000)  # the jerk-limited arm gets there
    s.send("mode", mode="synergy_absolute").wait(30).send("synergy", name=synergy)
    s.wait(30).send("amplitudes", preset="max").wait(1500)
    s.send("mode", mode="arm").wait(30)
    for _ in range(12):
        s.send("arm", step=[0.0, 0.0, 0.01]).wait(120)
    s.wait(6000).interlock(False).wait(50)
    return s


def grasp_cube() -> Session:
    """``_grasp`` of the cube at (-0.12, -1.05) with g1 (tripod), the palm 0.09 m behind it
    (so the fingers reach over it); ``grasp_cube.toml``."""
    over = [[-0.01, 0.01, 0.0]] * 12 + [[0.0, 0.01, 0.0]] * 12
    return _grasp("grasp_cube.toml", over, "g1")


def _pinch_closed(s: Session, synergy: str) -> Session:
    """On the absolute synergy screen: select ``synergy``, put two fingers down 11.5 cm apart
    one above the other in the middle of the screen (alpha1 = +50, the hand open; alpha2 =
    alpha3 = 0) and pinch them to 2 cm (alpha1 = -50, as closed as the synergy goes), lift
    them; the amplitudes stay."""
    s.send("mode", mode="synergy_absolute").wait(30).send("synergy", name=synergy).wait(30)
    mm = s.geometry["px_per_mm"]
    cx, cy = s.geometry["width"] / 2, s.geometry["height"] / 2
    wide = {1: (cx, cy - 57.5 * mm), 2: (cx, cy + 57.5 * mm)}
    tight = {1: (cx, cy - 10.0 * mm), 2: (cx, cy + 10.0 * mm)}
    s.down(wide).wait(400)
    s.move(lambda u: {i: lerp(wide[i], tight[i], u) for i in wide}, 800)
    return s.wait(1500).up([1, 2]).wait(100)


def _bottle_grasp() -> Session:
    """The standing bottle (``grasp_bottle.toml``: the default scene, the real synergies):
    tele-op steps take the palm 10 cm right and 27 cm away from home and 7 cm down, to
    (0.10, -0.93, 1.10) m, 11.8 cm behind the bottle's axis and 8 cm above the table; a pinch
    closes g1 around it (thumb, first and middle finger pads on it, ring and little finger
    curled); 7 steps up lift it to the top of the safe box, 7 cm.

    Chosen with ``probe_grasp.py``: every offset of the bottle within +-5 mm in x and y (2.5 mm
    grid) is lifted 7.1..7.3 cm and held, so this placement is the centre of a region wider
    than the probe; approaching in another order (the y steps first, or diagonally), which
    leaves the arm in another redundant posture, lifts it the same. Among the seed's g1..g8
    (precision and intermediate grasps only) g1 closed fully holds the 5 cm bottle best (g2
    lifts it too, 6.1..6.9 cm over the same grid, measured before the objects slept); the
    power grasp g9 is ``grasp_cylinder_power``."""
    s = Session(ANDROID, config="grasp_bottle.toml")
    s.wait(20).send("mode", mode="arm").wait(30).interlock(True).wait(50)
    steps = [[0.01, 0.0, 0.0]] * 10 + [[0.0, 0.01, 0.0]] * 27 + [[0.0, 0.0, -0.01]] * 7
    for step in steps:
        s.send("arm", step=step).wait(120)
    s.wait(9000)  # the jerk-limited arm gets there
    _pinch_closed(s, "g1")
    s.send("mode", mode="arm").wait(30)
    for _ in range(7):
        s.send("arm", step=[0.0, 0.0, 0.01]).wait(120)
    return s.wait(6000)


def grasp_bottle() -> Session:
    """``_bottle_grasp``: the bottle is lifted 7 cm and held for 2.5 s and more."""
    return _bottle_grasp().interlock(False).wait(50)


def _power_grasp(
    ahead: int = 27, down: int = 8, over: int = 10, trim: tuple[float, float] = (0.0, 0.005)
) -> Session:
    """The standing bottle (``grasp_cylinder_power.toml``: the default scene, the real
    synergies) in the power grasp g9 (power disk): 1 cm tele-op steps take the palm ``over``
    right (+x), ``ahead`` towards +y and ``down`` down, then one ``trim`` step (x, y) [m]; a
    pinch closes g9 round the bottle; 1 cm steps up to the top of the safe box lift it."""
    s = Session(ANDROID, config="grasp_cylinder_power.toml")
    s.wait(20).send("mode", mode="arm").wait(30).interlock(True).wait(50)
    steps = [[0.01, 0.0, 0.0]] * over + [[0.0, 0.01, 0.0]] * ahead + [[0.0, 0.0, -0.01]] * down
    steps.append([trim[0], trim[1], 0.0])
    for step in steps:
        s.send("arm", step=step).wait(120)
    s.wait(9000)  # the jerk-limited arm gets there
    _pinch_closed(s, "g9")
    s.send("mode", mode="arm").wait(30)
    for _ in range(down):
        s.send("arm", step=[0.0, 0.0, 0.01]).wait(120)
    return s.wait(6000).interlock(False).wait(50)


def grasp_cylinder_power() -> Session:
    """``_power_grasp``: the palm to (0.10, -0.925, 1.09) m, 12.5 cm behind the standing
    bottle's axis; the pinch closes g9's fingers round its far side and the thumb on its near
    side, and the palm going up 8 cm lifts it 7.4 cm; held for 2.5 s and more.

    Chosen with ``probe_grasp.py`` (the +-5 mm grid, 2.5 mm steps, of the bottle's start)
    around the placements that held in a 1 cm search: this one is the centre of the largest
    holding patch found, but the patch is not the whole grid: 15 of 25 offsets lift it 7.1..7.7
    cm, 7 of the 9 within +-2.5 mm; the others knock it over or miss it (bottle 2.5 mm
    towards +x with y at -2.5 or 0 mm). A power disk from above is more sensitive to the
    thumb's place across the bottle (x) than g1's tripod: its thumb meets the bottle's near
    side high up, and a bottle a few mm off tips before the fingers reach round it."""
    return _power_grasp()


def drop_all_zero() -> Session:
    """``_bottle_grasp`` (``drop_all_zero.toml``, the same settings), then the axes screen's
    All Zero: the hand opens flat (every hand joint to 0) as the arm heads for its zero
    posture, and the bottle falls."""
    s = _bottle_grasp()
    s.send("mode", mode="axes").wait(30).send("all_zero", confirm=True).wait(8000)
    return s.interlock(False).wait(50)


def fingertips_cube() -> Session:
    """The fingertip screen lifts the cube with three fingers (``fingertips_cube.toml``: the
    default scene, the palm box's bottom 5 cm lower, at 1.00 m, so that the fingertip plane
    can come down to the cube's middle). The plane goes 12 cm left (world -x) and 3 cm up, to
    1.10 m; thumb, first and middle finger touch down 4 cm around the cube's place on the
    screen (the hand comes over it, above it); the plane comes down 10 cm around the cube; the
    fingers pinch 2 cm each towards it (their goals 5 mm inside it, so the fingertips press);
    10 cm of plane up lift it, then 3 s of holding; the fingers lift last (the hand holds).

    Chosen with ``probe_grasp.py``: with the cube moved by any of -5, 0, +5 mm in x and in y it
    is lifted 7.5..8.3 cm and held, so the fingers' places are the centre of a region wider
    than that; the open places are as wide as the IK still answers (4.8 cm did not), the
    plane comes down only once the hand is over the cube (15 s: the legs from home)."""
    s = Session(IPAD, config="fingertips_cube.toml")
    s.wait(20).send("mode", mode="fingertips").wait(30).interlock(True).wait(50)
    for offset in [[-0.01, 0.0, 0.0]] * 12 + [[0.0, 0.0, 0.01]] * 3:
        s.send("plane", offset=offset).wait(60)
    mm = s.geometry["px_per_mm"]
    cube = (100.0, 50.0)  # the cube's place on the screen [mm]: world (-0.12, -1.05)

    def at(dx: float, dy: float) -> Point:
        return ((cube[0] + dx) * mm, (cube[1] + dy) * mm)

    open_ = {1: at(-0.5, 40.0), 2: at(-11.0, -40.0), 3: at(11.0, -40.0)}
    closed = {1: at(-0.5, 20.0), 2: at(-11.0, -20.0), 3: at(11.0, -20.0)}
    s.down({1: open_[1]}).wait(40).down({2: open_[2]}).wait(40).down({3: open_[3]})
    s.wait(15000)  # the hand comes over, in 2 cm legs
    for _ in range(10):
        s.send("plane", offset=[0.0, 0.0, -0.01]).wait(500)
    s.wait(2000)
    s.move(lambda u: {i: lerp(open_[i], closed[i], u) for i in open_}, 600, rate_hz=60)
    s.wait(2000)
    for _ in range(10):
        s.send("plane", offset=[0.0, 0.0, 0.01]).wait(500)
    s.wait(3000).up([3]).wait(40).up([2]).wait(40).up([1]).wait(100)
    return s.interlock(False).wait(50)


def malformed() -> Session:
    """A log whose line 4 is a pointers frame with a string coordinate."""
    s = Session(SEED_TABLET)
    s.wait(20).send("mode", mode="synergy_absolute").wait(20)
    s.send("pointers", events=[{"id": 1, "phase": "down", "x": "a", "y": 3}])
    s.wait(20).send("heartbeat")
    return s


SCENARIOS: dict[str, Callable[[], Session]] = {
    "pinch_absolute": pinch_absolute,
    "rotate_relative": rotate_relative,
    "arm_gesture": arm_gesture,
    "count_changes": count_changes,
    "fingertips_lift_return": fingertips_lift_return,
    "interlock_release": interlock_release,
    "heartbeat_loss": heartbeat_loss,
    "stop_axes": stop_axes,
    "all_zero": all_zero,
    "arm_teleop": arm_teleop,
    "plane_fingertips": plane_fingertips,
    "speed_scale": speed_scale,
    "physics_reset": physics_reset,
    "grasp_cube": grasp_cube,
    "grasp_bottle": grasp_bottle,
    "drop_all_zero": drop_all_zero,
    "grasp_cylinder_power": grasp_cylinder_power,
    "fingertips_cube": fingertips_cube,
    "malformed": malformed,
}
WITHOUT_GOLDEN = frozenset({"malformed"})


def config_for(log: Path) -> Path:
    """The replay config of ``log``: ``NAME.toml`` beside it if there is one, else
    ``replay.toml``."""
    own = log.with_suffix(".toml")
    return own if own.exists() else CONFIG


def golden_text(log: Path) -> str:
    """The replay output of ``log`` with its config (``config_for``)."""
    from mtrc.config import load_settings
    from mtrc.server.replay import replay

    out = io.StringIO()
    replay(log, load_settings(config_for(log)), out)
    return out.getvalue()


def main(argv: Sequence[str]) -> int:
    import synthetic_synergies

    check = "--check" in argv
    if not check:
        synthetic_synergies.write(HERE / "synergies")
    failures = 0
    for name, scenario in SCENARIOS.items():
        log = HERE / f"{name}.jsonl"
        text = scenario().text()
        if check:
            if log.read_text() != text:
                print(f"{log.name}: differs from its scenario")
                failures += 1
        else:
            log.write_text(text)
        if name in WITHOUT_GOLDEN:
            continue
        golden = HERE / f"{name}.replay.jsonl"
        output = golden_text(log)
        if check:
            if golden.read_text() != output:
                print(f"{golden.name}: replay differs")
                failures += 1
        else:
            golden.write_text(output)
            print(f"wrote {log.name} ({len(text.splitlines())} lines), {golden.name}")
        if name == "grasp_bottle":
            failures += _bench_commands(output, check)
    return 1 if failures else 0


def _bench_commands(grasp_bottle_output: str, check: bool) -> int:
    """Write (or with ``check`` compare) ``mtrc bench physics``'s grasp commands, taken from
    the bottle grasp's golden output; the number of files that differ."""
    from mtrc.bench import physics

    path = HERE.parents[1] / "mtrc" / "bench" / physics.GRASP_COMMANDS
    text = physics.grasp_commands_file(grasp_bottle_output)
    if not check:
        path.write_text(text)
        print(f"wrote {path.name}")
    elif path.read_text() != text:
        print(f"{path.name}: differs from the grasp_bottle golden's commands")
        return 1
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    sys.exit(main(sys.argv[1:]))
