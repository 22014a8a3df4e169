"""`mtrc serve --backend mujoco` end to end, as a new user starts it: the page's pinch closes
the simulated hand in the physics, `state.scene` shows the five objects resting on the table,
and `scene_reset` is taken."""

from __future__ import annotations

from pathlib import Path

from bridge_harness import wait_for
from test_serve_e2e import flexion, joints, page_on, serving


def test_mujoco_a_pinch_closes_the_physics_hand_among_objects_resting_on_the_table(
    tmp_path: Path,
) -> None:
    with serving("mujoco", {}, tmp_path) as server, page_on(server.port) as page:
        state = page.take_control()
        objects = state["scene"]["objects"]
        assert [o["name"] for o in objects] == ["bottle", "cube", "ball", "box", "mug"]
        assert all(o["on_table"] for o in objects) and state["scene"]["detail"] is None
        page.send("mode", mode="synergy_absolute")
        page.send("synergy", name="g1")
        page.engage()
        page.pinch(900.0, 900.0, frames=3, down=True)
        opened = flexion(joints(page.wait_state(lambda s: s["robot"] == "ok", "ok")))
        page.pinch(900.0, 250.0)
        page.wait_state(
            lambda s: flexion(joints(s)) > opened + 0.5, "the physics hand measured closing"
        )
        page.lift(250.0)
        page.send("scene_reset")
        page.send("stop")
        state = page.wait_state(lambda s: s["scene"]["detail"] is None, "the scene after reset")
        assert all(o["on_table"] for o in state["scene"]["objects"])
        assert wait_for(lambda: page.state is not None and page.state["robot"] == "ok")
        assert page.errors == []
