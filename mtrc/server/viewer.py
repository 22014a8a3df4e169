"""The 3D view: viser shows the robot at its measured pose, a ghost of its targets, the palm
target (a frame: palm down, turned by its yaw), the fingertip goals, the fingertip-mapping
plane and the palm safe box (world frame, z up, metres), so that target and actual can be
compared at a glance. The camera starts in front of the safe box (where the operator stands,
world -y), framing it and the hand; the table is drawn dark so the light hand stands out. On
the physics backend it also shows the table plate and the objects where the physics has them
(``state.scene``).

The robot comes from the URDF (``description.urdf_text()``) through pinocchio: its visual
shapes (boxes, cylinders, spheres) become three batched meshes whose instance poses are the
shapes' world placements, so a frame costs one forward kinematics and a few array updates
instead of one scene-node update per link (viser's ``ViserUrdf`` takes ~7.5 ms per update on
this robot). The ghost is the same meshes, translucent, at the targets.

Threads: viser runs its own server thread on loopback (``127.0.0.1:port``; the main server
relays it, see ``app.py``). ``RobotViewer.offer`` is called from the event loop and only puts
the latest values into a one-slot mailbox; an updater thread applies them at <= ``rate_hz``,
and only when something moved, so the view never delays the control path.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import trimesh
import viser
from scipy.spatial.transform import Rotation

from mtrc.control.palm_yaw import palm_down_quaternion
from mtrc.kinematics import description
from mtrc.kinematics.model import RobotModel
from mtrc.robot.physics.model import Piece, object_pieces
from mtrc.scene_settings import SceneSettings
from mtrc.touch.server_messages import StateSnapshot

_log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
Vec3 = tuple[float, float, float]

GHOST_COLOR: Final = (90, 170, 255)
GHOST_OPACITY: Final = 0.3
PALM_TARGET_COLOR: Final = (230, 40, 40)
FINGERTIP_COLORS: Final = ((240, 120, 20), (40, 160, 60), (40, 90, 220), (160, 60, 200), (0, 0, 0))
SAFE_BOX_COLOR: Final = (30, 160, 60)
TABLE_COLOR: Final = (34, 40, 50)
"""The table and base plate (the URDF's fixed shapes): dark, for contrast with the hand."""
PLANE_COLOR: Final = (40, 120, 230)
PLANE_OPACITY: Final = 0.22
MOVED_EPS: Final = 1e-6
"""A joint change below this [rad] is not redrawn."""
OBJECT_MOVED_EPS: Final = 1e-4
"""An object's move below this [m, and in quaternion components] is not redrawn (objects at
rest jitter by far less)."""


@dataclass(frozen=True)
class Frame:
    """What one view update shows; joint values [rad] in ``RobotModel.joint_names`` order,
    positions [m] in the world frame."""

    measured: tuple[float, ...]
    target: tuple[float, ...] | None
    palm: Vec3 | None
    fingertips: tuple[Vec3, ...]
    palm_yaw: float | None = None
    """The palm target's yaw [rad] (about world z, from palm down), None if not known."""
    plane: tuple[Vec3, Vec3, Vec3, Vec3] | None = None
    """The fingertip-mapping plane's corners [m] (the touch area's corners), or None."""
    objects: tuple[tuple[str, Vec3, tuple[float, float, float, float]], ...] = ()
    """The physics scene's objects: name, position [m], quaternion ``wxyz``."""


def _objects_moved(
    new: tuple[tuple[str, Vec3, tuple[float, float, float, float]], ...],
    old: tuple[tuple[str, Vec3, tuple[float, float, float, float]], ...],
) -> bool:
    """Whether any object appeared, went or moved by more than ``OBJECT_MOVED_EPS``."""
    if [n for n, _, _ in new] != [n for n, _, _ in old]:
        return True
    return any(
        max(abs(a - b) for a, b in zip((*p, *q), (*p0, *q0), strict=True)) > OBJECT_MOVED_EPS
        for (_, p, q), (_, p0, q0) in zip(new, old, strict=True)
    )


def _piece_mesh(piece: Piece) -> trimesh.Trimesh:
    """One primitive of an object as a mesh in the object's frame."""
    if piece.kind == "box":
        mesh = trimesh.creation.box(extents=[2.0 * v for v in piece.size])
    elif piece.kind == "cylinder":
        mesh = trimesh.creation.cylinder(
            radius=piece.size[0], height=2.0 * piece.size[1], sections=24
        )
    else:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=piece.size[0])
    w, x, y, z = piece.quat
    transform = np.eye(4)
    transform[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    transform[:3, 3] = piece.pos
    mesh.apply_transform(transform)
    result: trimesh.Trimesh = mesh
    return result


class _Shapes:
    """The URDF's visual shapes of one kind as a batched mesh, posed by pinocchio."""

    def __init__(self, indices: list[int], scales: FloatArray, colors: npt.NDArray[np.uint8]):
        self.indices = indices
        self.scales = scales
        self.colors = colors


def _unit_meshes() -> dict[str, trimesh.Trimesh]:
    """Unit box (half sides 1), cylinder (radius 1, half length 1, along z) and sphere."""
    return {
        "box": trimesh.creation.box(extents=(2.0, 2.0, 2.0)),
        "cylinder": trimesh.creation.cylinder(radius=1.0, height=2.0, sections=20),
        "sphere": trimesh.creation.icosphere(subdivisions=2, radius=1.0),
    }


def _kind_and_scale(geometry: Any) -> tuple[str, Vec3] | None:
    name = type(geometry).__name__
    if name == "Box":
        hx, hy, hz = (float(v) for v in geometry.halfSide)
        return "box", (hx, hy, hz)
    if name == "Cylinder":
        r, h = float(geometry.radius), float(geometry.halfLength)
        return "cylinder", (r, r, h)
    if name == "Sphere":
        r = float(geometry.radius)
        return "sphere", (r, r, r)
    return None


def camera_for(box: Sequence[Sequence[float]]) -> tuple[Vec3, Vec3]:
    """The camera's start (position, look-at) [m]: in front of the safe box (world -y, where
    the operator stands), to the right and above, at a distance that frames the box and the
    hand in it."""
    (x0, x1), (y0, y1), (z0, z1) = box
    centre = ((x0 + x1) / 2.0, (y0 + y1) / 2.0, (z0 + z1) / 2.0)
    size = max(x1 - x0, y1 - y0, z1 - z0, 0.2)
    position = (centre[0] + 0.15 * size, centre[1] - 1.85 * size, centre[2] + 0.9 * size)
    return position, centre


def safe_box_edges(box: Sequence[Sequence[float]]) -> FloatArray:
    """The 12 edges of an axis-aligned box ``[[x0, x1], [y0, y1], [z0, z1]]`` [m], (12, 2, 3)."""
    (x0, x1), (y0, y1), (z0, z1) = box
    corners = np.array(
        [[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], dtype=np.float64
    )
    edges = [
        (a, b)
        for a in range(8)
        for b in range(a + 1, 8)
        if bin(a ^ b).count("1") == 1  # corners differing in one coordinate
    ]
    return np.array([[corners[a], corners[b]] for a, b in edges])


class RobotPoser:
    """World poses of the URDF's visual shapes for a joint configuration (pinocchio).

    Owns its pinocchio ``Data``, so it may run on a thread of its own.
    """

    def __init__(self, model: RobotModel) -> None:
        text = description.urdf_text()
        self.pin_model = model.pin_model
        self.data = self.pin_model.createData()
        self.geom_model = pin.buildGeomFromUrdfString(self.pin_model, text, pin.GeometryType.VISUAL)
        self.geom_data = pin.GeometryData(self.geom_model)
        self.kinds: dict[str, _Shapes] = {}
        grouped: dict[str, tuple[list[int], list[Vec3], list[tuple[int, int, int]]]] = {}
        self.static: set[int] = set()
        for index, obj in enumerate(self.geom_model.geometryObjects):
            found = _kind_and_scale(obj.geometry)
            if found is None:
                continue
            kind, scale = found
            rgb = tuple(round(255 * float(c)) for c in list(obj.meshColor)[:3])
            entry = grouped.setdefault(kind, ([], [], []))
            entry[0].append(index)
            entry[1].append(scale)
            entry[2].append((rgb[0], rgb[1], rgb[2]))
            if int(obj.parentJoint) == 0:
                self.static.add(index)
        for kind, (indices, scales, colors) in grouped.items():
            self.kinds[kind] = _Shapes(
                indices,
                np.array(scales, dtype=np.float64),
                np.array(colors, dtype=np.uint8),
            )

    def poses(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Positions (n, 3) [m] and quaternions (n, 4) ``wxyz`` of every geometry object."""
        pin.forwardKinematics(self.pin_model, self.data, q)
        pin.updateGeometryPlacements(self.pin_model, self.data, self.geom_model, self.geom_data)
        placements = self.geom_data.oMg
        positions = np.array([np.asarray(m.translation) for m in placements])
        rotations = np.array([np.asarray(m.rotation) for m in placements])
        xyzw = Rotation.from_matrix(rotations).as_quat()
        return positions, np.roll(xyzw, 1, axis=1)


class RobotViewer:
    """viser's 3D view of the robot, updated from an updater thread.

    Args:
        model: the robot model (its joint order is the order of ``Frame`` values).
        port: viser's port on ``host``; if taken viser picks the next free one (``port``).
        host: viser's interface; keep the default loopback and reach it through the relay.
        safe_box: the palm safe box ``[[x0, x1], [y0, y1], [z0, z1]]`` [m].
        rate_hz: at most this many view updates per second.
        scene: the physics backend's table and objects; shown once a frame carries object
            poses (None: no objects).
    """

    def __init__(
        self,
        model: RobotModel,
        port: int = 8080,
        host: str = "127.0.0.1",
        safe_box: Sequence[Sequence[float]] = description.SAFE_BOX,
        rate_hz: float = 30.0,
        scene: SceneSettings | None = None,
    ) -> None:
        self.poser = RobotPoser(model)
        self._scene = scene
        self._objects: dict[str, Any] = {}
        self._last_objects: tuple[tuple[str, Vec3, tuple[float, float, float, float]], ...] = ()
        self._nq = model.nq
        self._host = host
        self._requested_port = port
        self._safe_box = safe_box
        self._period = 1.0 / rate_hz
        self._slot: Frame | None = None
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.server: viser.ViserServer | None = None
        self._last_measured: FloatArray | None = None
        self._last_target: FloatArray | None = None
        self._last_marks: tuple[Vec3 | None, tuple[Vec3, ...], float | None] = (None, (), None)
        self.updates = 0
        """View updates applied so far (for tests and diagnostics)."""

    # --- life ------------------------------------------------------------------------------

    def start(self) -> None:
        """Start viser (quietly: its banner names the loopback port, not the relay) and the
        updater thread."""
        with contextlib.redirect_stdout(io.StringIO()):
            self.server = viser.ViserServer(
                host=self._host, port=self._requested_port, verbose=False
            )
        self._build_scene(self.server)
        self._thread = threading.Thread(target=self._run, name="mtrc-viewer", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """The port viser actually listens on."""
        assert self.server is not None, "the viewer is not started"
        return int(self.server.get_port())

    @property
    def ws_url(self) -> str:
        """viser's websocket (and HTTP) address on loopback."""
        return f"ws://{self._host}:{self.port}"

    def close(self) -> None:
        """Stop the updater thread and viser."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self.server is not None:
            with contextlib.redirect_stdout(io.StringIO()):
                self.server.stop()
            self.server = None

    def clients(self) -> int:
        """How many browsers show the view now."""
        return 0 if self.server is None else len(self.server.get_clients())

    # --- updates ---------------------------------------------------------------------------

    def offer(self, frame: Frame) -> None:
        """Make ``frame`` the next one to show (replacing an unshown one); never blocks long."""
        with self._lock:
            self._slot = frame
        self._wake.set()

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait()
            self._wake.clear()
            if self._stop.is_set():
                return
            with self._lock:
                frame, self._slot = self._slot, None
            if frame is not None:
                try:
                    self.apply(frame)
                except Exception:
                    _log.exception("3D view update failed")
            self._stop.wait(self._period)

    def apply(self, frame: Frame) -> bool:
        """Show ``frame`` now (on the calling thread); False if nothing changed."""
        if self.server is None:
            return False
        changed = False
        measured = np.asarray(frame.measured, dtype=np.float64)
        measured_ok = measured.shape == (self._nq,) and bool(np.all(np.isfinite(measured)))
        if measured_ok and self._moved(measured, self._last_measured):
            self._pose(self._robot, measured)
            self._last_measured = measured
            changed = True
        target = None if frame.target is None else np.asarray(frame.target, dtype=np.float64)
        ghost_ok = (
            target is not None and target.shape == (self._nq,) and bool(np.all(np.isfinite(target)))
        )
        if ghost_ok and target is not None:
            if self._moved(target, self._last_target):
                self._pose(self._ghost, target)
                self._last_target = target
                changed = True
            self._show(self._ghost, True)
        else:
            self._show(self._ghost, False)
        marks = (frame.palm, frame.fingertips, frame.palm_yaw)
        if marks != self._last_marks:
            self._marks(frame.palm, frame.fingertips, frame.palm_yaw)
            self._last_marks = marks
            changed = True
        if frame.plane != self._plane_corners:
            self._show_plane(frame.plane)
            changed = True
        if _objects_moved(frame.objects, self._last_objects):
            self._place_objects(frame.objects)
            self._last_objects = frame.objects
            changed = True
        if changed:
            self.updates += 1
        return changed

    @staticmethod
    def _moved(q: FloatArray, last: FloatArray | None) -> bool:
        return last is None or float(np.max(np.abs(q - last))) > MOVED_EPS

    # --- scene -----------------------------------------------------------------------------

    def _build_scene(self, server: viser.ViserServer) -> None:
        server.gui.configure_theme(show_logo=False, show_share_button=False)
        server.gui.main_panel.minimize()
        position, look_at = camera_for(self._safe_box)
        server.initial_camera.position = position
        server.initial_camera.look_at = look_at
        server.scene.set_up_direction("+z")
        server.scene.configure_default_lights(True, cast_shadow=False)  # shadows cost the most
        server.scene.add_grid("/floor", width=4.0, height=4.0, cell_size=0.25)
        meshes = _unit_meshes()
        home = np.array(
            [description.HOME_POSE.get(n, 0.0) for n in self.poser.pin_model.names[1:]],
            dtype=np.float64,
        )
        positions, wxyzs = self.poser.poses(home)
        self._robot: dict[str, Any] = {}
        self._ghost: dict[str, Any] = {}
        for kind, shapes in self.poser.kinds.items():
            mesh = meshes[kind]
            idx = shapes.indices
            colors = shapes.colors.copy()
            colors[[k for k, i in enumerate(idx) if i in self.poser.static]] = TABLE_COLOR
            self._robot[kind] = server.scene.add_batched_meshes_simple(
                f"/robot/{kind}",
                vertices=mesh.vertices,
                faces=mesh.faces,
                batched_wxyzs=wxyzs[idx],
                batched_positions=positions[idx],
                batched_scales=shapes.scales,
                batched_colors=colors,
                cast_shadow=False,
                lod="off",
            )
            moving = [k for k, i in enumerate(idx) if i not in self.poser.static]
            ghost_idx = [idx[k] for k in moving]
            self._ghost[kind] = (
                server.scene.add_batched_meshes_simple(
                    f"/ghost/{kind}",
                    vertices=mesh.vertices,
                    faces=mesh.faces,
                    batched_wxyzs=wxyzs[ghost_idx],
                    batched_positions=positions[ghost_idx],
                    batched_scales=shapes.scales[moving],
                    batched_colors=GHOST_COLOR,
                    opacity=GHOST_OPACITY,
                    cast_shadow=False,
                    lod="off",
                    visible=False,
                ),
                ghost_idx,
            )
        server.scene.add_line_segments(
            "/safe_box",
            points=safe_box_edges(self._safe_box),
            colors=SAFE_BOX_COLOR,
            thickness=2.0,
            thickness_units="screen",
        )
        self._palm = server.scene.add_frame(
            "/goals/palm",
            axes_length=0.06,
            axes_radius=0.004,
            origin_radius=0.012,
            origin_color=PALM_TARGET_COLOR,
            visible=False,
        )
        self._tips = [
            server.scene.add_icosphere(
                f"/goals/fingertip_{i}", radius=0.011, color=color, visible=False
            )
            for i, color in enumerate(FINGERTIP_COLORS)
        ]
        self._plane: Any = None
        self._plane_corners: tuple[Vec3, ...] | None = None
        if self._scene is not None:
            self._add_objects(server, self._scene)

    def _add_objects(self, server: viser.ViserServer, scene: SceneSettings) -> None:
        """The table plate and one mesh per object, hidden until the physics places them."""
        (x0, x1), (y0, y1) = scene.table_x, scene.table_y
        bottom = description.TABLE_TOP_Z
        self._objects["/scene/table"] = server.scene.add_box(
            "/scene/table",
            color=(160, 128, 92),
            dimensions=(x1 - x0, y1 - y0, max(scene.table_z - bottom, 0.01)),
            position=((x0 + x1) / 2, (y0 + y1) / 2, (scene.table_z + bottom) / 2),
            visible=False,
        )
        for obj in scene.objects:
            mesh: Any = trimesh.util.concatenate([_piece_mesh(p) for p in object_pieces(obj)])
            r, g, b = (round(255 * c) for c in obj.color)
            self._objects[obj.name] = server.scene.add_mesh_simple(
                f"/scene/{obj.name}",
                vertices=mesh.vertices,
                faces=mesh.faces,
                color=(r, g, b),
                visible=False,
            )

    def _place_objects(
        self, objects: tuple[tuple[str, Vec3, tuple[float, float, float, float]], ...]
    ) -> None:
        """Move the objects to their poses; the table shows while any object does."""
        assert self.server is not None
        with self.server.atomic():
            for name, position, wxyz in objects:
                node = self._objects.get(name)
                if node is None:
                    continue
                node.position = position
                node.wxyz = wxyz
                if not node.visible:
                    node.visible = True
            table = self._objects.get("/scene/table")
            if table is not None and table.visible != bool(objects):
                table.visible = bool(objects)

    def _pose(self, handles: dict[str, Any], q: FloatArray) -> None:
        positions, wxyzs = self.poser.poses(q)
        assert self.server is not None
        with self.server.atomic():
            for kind, handle in handles.items():
                if isinstance(handle, tuple):
                    node, idx = handle
                else:
                    node, idx = handle, self.poser.kinds[kind].indices
                node.batched_positions = positions[idx].astype(np.float32)
                node.batched_wxyzs = wxyzs[idx].astype(np.float32)

    @staticmethod
    def _show(handles: dict[str, Any], visible: bool) -> None:
        for handle in handles.values():
            node = handle[0] if isinstance(handle, tuple) else handle
            if node.visible != visible:
                node.visible = visible

    def _show_plane(self, corners: tuple[Vec3, ...] | None) -> None:
        """The fingertip plane as a translucent quad (re-added when it moves: seldom)."""
        assert self.server is not None
        self._plane_corners = corners
        if self._plane is not None:
            self._plane.remove()
            self._plane = None
        if corners is None or not all(math.isfinite(v) for c in corners for v in c):
            return
        self._plane = self.server.scene.add_mesh_simple(
            "/goals/plane",
            vertices=np.array(corners, dtype=np.float32),
            faces=np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32),
            color=PLANE_COLOR,
            opacity=PLANE_OPACITY,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )

    def _marks(self, palm: Vec3 | None, tips: tuple[Vec3, ...], yaw: float | None) -> None:
        if palm is not None and all(math.isfinite(v) for v in palm):
            self._palm.position = palm
            x, y, z, w = palm_down_quaternion(
                yaw if yaw is not None and math.isfinite(yaw) else 0.0
            )
            self._palm.wxyz = (w, x, y, z)
            self._palm.visible = True
        elif self._palm.visible:
            self._palm.visible = False
        for i, node in enumerate(self._tips):
            if i < len(tips) and all(math.isfinite(v) for v in tips[i]):
                node.position = tips[i]
                node.visible = True
            elif node.visible:
                node.visible = False


def _number(value: float | None) -> float:
    """A joint value of a snapshot (NaN, or null on the wire, before it is known) as a float."""
    return math.nan if value is None else float(value)


def _joints_in(
    names: Sequence[str], values: Sequence[float | None], joint_order: Sequence[str]
) -> tuple[float, ...]:
    """``values`` (in ``names`` order) in ``joint_order``; a joint missing from ``names`` reads
    NaN (the frame is not shown). The Runtime's snapshot is in the model's order already."""
    if len(names) == len(joint_order) and all(
        a == b for a, b in zip(names, joint_order, strict=True)
    ):
        return tuple(_number(v) for v in values)
    index = {name: i for i, name in enumerate(names)}
    order = [index.get(name, -1) for name in joint_order]
    return tuple(_number(values[i]) if 0 <= i < len(values) else math.nan for i in order)


def frame_from(snapshot: StateSnapshot, joint_order: Sequence[str]) -> Frame:
    """The ``Frame`` of one tick's snapshot (``Runtime.snapshot``): joint values [rad] in
    ``joint_order``, the palm target and its yaw, the fingertip plane, the fingertips and the
    scene's objects (quaternions turned from ``xyzw`` to ``wxyz``)."""
    joints = snapshot.joints
    objects = tuple(
        (obj.name, obj.position, (obj.quaternion[3], *obj.quaternion[:3]))
        for obj in (snapshot.scene.objects if snapshot.scene is not None else ())
    )
    plane = snapshot.plane
    return Frame(
        measured=_joints_in(joints.names, joints.measured, joint_order),
        target=_joints_in(joints.names, joints.target, joint_order),
        palm=snapshot.palm,
        fingertips=tuple(tip.world for tip in snapshot.fingertips if tip.world is not None),
        palm_yaw=snapshot.palm_yaw,
        plane=(plane[0], plane[1], plane[2], plane[3]) if plane and len(plane) == 4 else None,
        objects=objects,
    )
