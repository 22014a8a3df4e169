"""Configuration of the physics backend's scene: the TOML section ``[scene]``.

The table top the objects stand on, and the graspable objects (shape, size, mass, friction,
where they start). This module imports only pydantic, so ``mtrc.config`` includes it without
pulling in MuJoCo (docs/architecture.md "Dependency rules": ``touch`` reads the configuration
and must not reach ``robot``).

Frames and units: world frame (origin on the floor below the arm base, z up) [m], masses [kg],
angles [rad]. An object starts resting on the table top at ``position`` (its x, y), turned by
``yaw`` about world z.

Shapes and their ``size`` [m]:

- ``box``: ``[x, y, z]``, the full side lengths.
- ``cylinder``: ``[radius, length]``; standing on its end, or lying with its axis along the
  (yawed) world x when ``lying`` is true.
- ``sphere``: ``[radius]``.
- ``mug``: ``[outer radius, height, wall]``: an open cylinder shell of 12 wall pieces on a
  bottom disc, with a handle on its +x side (built from primitives).

Defaults: a table top at z = 0.97 m. The seed puts the palm's home "about 20 cm above the
plate" (palm home z = 1.17 m); the palm safe box reaches down to z = 1.05 m, where the palm's
underside (0.012 m below the palm frame) is 6.8 cm above the table: low enough for the fingers
to close around the objects below, which are 3..10 cm tall (the standing bottle, 10 cm, is
grasped with the palm at 1.10 m). The five default objects are
everyday things of their real size, mass and friction, spread under the hand's reach
(fingertips reach about 0.19 m beyond the palm along world -y at home).
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = ["DEFAULT_OBJECTS", "SHAPE_SIZES", "SceneObject", "SceneSettings"]

Shape = Literal["box", "cylinder", "sphere", "mug"]

SHAPE_SIZES: dict[str, int] = {"box": 3, "cylinder": 2, "sphere": 1, "mug": 3}
"""How many numbers each shape's ``size`` has."""

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,31}$")


class SceneObject(BaseModel):
    """One graspable object (module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    """A short lowercase name (``bottle``), unique in the scene."""
    shape: Shape
    size: tuple[float, ...]
    """Dimensions [m] as the shape needs them (module docstring)."""
    mass: float = Field(gt=0.001, le=5.0)
    """[kg]."""
    friction: float = Field(0.5, gt=0.0, le=2.0)
    """Sliding friction coefficient against the table (MuJoCo takes the larger of two
    touching surfaces' coefficients; the fingers' is 1.0, rubber-like)."""
    position: tuple[float, float]
    """Where it starts on the table: world x, y [m]."""
    yaw: float = Field(0.0, ge=-3.15, le=3.15)
    """Turn about world z [rad]."""
    lying: bool = False
    """Cylinders only: lying on its side, axis along the yawed x."""
    color: tuple[float, float, float] = (0.8, 0.3, 0.2)
    """RGB, 0..1, for the 3D view."""

    @field_validator("name")
    @classmethod
    def _name(cls, name: str) -> str:
        if not _NAME.match(name):
            raise ValueError("must be lowercase letters, digits and _ (1..32), a letter first")
        return name

    @model_validator(mode="after")
    def _size_fits_shape(self) -> SceneObject:
        wanted = SHAPE_SIZES[self.shape]
        if len(self.size) != wanted:
            raise ValueError(f"a {self.shape} needs {wanted} size numbers [m], not {self.size}")
        if not all(0.005 <= v <= 0.5 for v in self.size):
            raise ValueError(f"every size must be within 0.005..0.5 m, not {self.size}")
        if self.shape == "mug" and not 2.0 * self.size[2] < self.size[0]:
            raise ValueError("a mug's wall must be thinner than half its radius")
        if self.lying and self.shape != "cylinder":
            raise ValueError("only a cylinder can be lying")
        return self

    @property
    def half_height(self) -> float:
        """Height of its centre above the table top when resting [m]."""
        if self.shape == "box":
            return self.size[2] / 2.0
        if self.shape == "cylinder":
            return self.size[0] if self.lying else self.size[1] / 2.0
        if self.shape == "sphere":
            return self.size[0]
        return self.size[1] / 2.0


DEFAULT_OBJECTS: tuple[SceneObject, ...] = (
    SceneObject(
        name="bottle",  # a 0.2 l plastic juice bottle, full, standing
        shape="cylinder",
        size=(0.025, 0.10),
        mass=0.2,
        friction=0.4,
        position=(0.11, -1.05),
        color=(0.3, 0.6, 0.9),
    ),
    SceneObject(
        name="cube",  # a 5 cm wooden toy block
        shape="box",
        size=(0.05, 0.05, 0.05),
        mass=0.085,
        friction=0.5,
        position=(-0.12, -1.05),
        color=(0.85, 0.65, 0.3),
    ),
    SceneObject(
        name="ball",  # a tennis ball
        shape="sphere",
        size=(0.033,),
        mass=0.058,
        friction=0.9,
        position=(0.32, -1.05),
        color=(0.8, 0.9, 0.2),
    ),
    SceneObject(
        name="box",  # a small cardboard box (tea, soap)
        shape="box",
        size=(0.09, 0.06, 0.035),
        mass=0.1,
        friction=0.5,
        position=(-0.08, -1.27),
        color=(0.9, 0.9, 0.85),
    ),
    SceneObject(
        name="mug",  # a ceramic coffee mug
        shape="mug",
        size=(0.04, 0.09, 0.006),
        mass=0.3,
        friction=0.5,
        position=(0.2, -1.27),
        color=(0.9, 0.2, 0.2),
    ),
)
"""The default scene's objects (sizes, masses and friction of the real things)."""


class SceneSettings(BaseModel):
    """The ``[scene]`` section: the physics backend's table and objects."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    table_z: float = Field(0.97, ge=0.80, le=1.04)
    """Height of the table top the objects stand on [m, world] (module docstring); the
    robot's own table is at 0.80 m, and this plate stands on it."""
    table_x: tuple[float, float] = (-0.35, 0.55)
    table_y: tuple[float, float] = (-1.45, -0.75)
    """The plate's extent in world x and y [m]: under the whole reach of the palm safe box."""
    objects: tuple[SceneObject, ...] = DEFAULT_OBJECTS
    """The graspable objects; ``[[scene.objects]]`` tables in TOML."""

    @model_validator(mode="after")
    def _objects_fit(self) -> SceneSettings:
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError(f"object names must be unique, got {names}")
        for low, high in (self.table_x, self.table_y):
            if not low < high:
                raise ValueError(f"a table range must have lower < upper, got [{low}, {high}]")
        for o in self.objects:
            x, y = o.position
            inside_x = self.table_x[0] <= x <= self.table_x[1]
            if not (inside_x and self.table_y[0] <= y <= self.table_y[1]):
                raise ValueError(f"object {o.name!r} at {o.position} is not on the table")
        return self
