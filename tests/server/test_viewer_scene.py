"""The 3D view shows the physics backend's objects where the physics has them."""

from __future__ import annotations

import numpy as np

from mtrc.clock import VirtualClock
from mtrc.config import load_settings
from mtrc.kinematics.model import RobotModel
from mtrc.server.runtime import Runtime
from mtrc.server.viewer import RobotViewer, frame_from
from mtrc.touch.server_messages import JointsState, SpeedScaleState, StateSnapshot


def test_the_view_draws_the_scene_objects_at_their_physics_poses() -> None:
    settings = load_settings(**{"robot.backend": "mujoco"})
    model = RobotModel.build()
    clock = VirtualClock()
    runtime = Runtime(settings, clock, ik_inline=True, model=model)
    runtime.start()
    viewer = RobotViewer(model, port=0, scene=settings.scene)
    viewer.start()
    try:
        for _ in range(30):
            runtime.poll(clock.advance(0.01))
        state = runtime.state()
        frame = frame_from(runtime.snapshot(), list(model.joint_names))
        assert [name for name, _, _ in frame.objects] == [o.name for o in settings.scene.objects]
        assert viewer.apply(frame)
        for obj in state["scene"]["objects"]:
            node = viewer._objects[obj["name"]]
            assert node.visible
            assert np.allclose(node.position, obj["position"], atol=1e-6)
            x, y, z, w = obj["quaternion"]
            assert np.allclose(node.wxyz, (w, x, y, z), atol=1e-6)
        assert viewer._objects["/scene/table"].visible
        assert not viewer.apply(frame)  # nothing moved: nothing redrawn
    finally:
        viewer.close()
        runtime.close()


def test_without_scene_poses_no_object_is_shown() -> None:
    settings = load_settings()
    model = RobotModel.build()
    viewer = RobotViewer(model, port=0, scene=settings.scene)
    viewer.start()
    try:
        names = list(model.joint_names)
        zeros: list[float | None] = [0.0] * len(names)
        snapshot = StateSnapshot(
            t=0.0,
            robot="ok",
            initialized=True,
            interlock=False,
            mode=None,
            joints=JointsState(names=names, target=zeros, current_target=zeros, measured=zeros),
            gestures=[],
            amplitudes=(0.0, 0.0, 0.0),
            palm=None,
            fingertips=[],
            ik=None,
            speed_scale=SpeedScaleState(value=1.0, max=1.0),
            scene=None,
        )
        frame = frame_from(snapshot, names)
        viewer.apply(frame)
        assert frame.objects == ()
        assert not any(node.visible for node in viewer._objects.values())
    finally:
        viewer.close()
