"""What friction needs of a robot (a :class:`forceobs.model.Robot` has it): a structural type, so
that ``friction/`` stays below ``model/``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from forceobs.friction.law import FrictionModel


class RobotJoints(Protocol):
    """A robot's name, its velocity DoF (names, count) and its default friction."""

    @property
    def name(self) -> str: ...

    @property
    def dof_names(self) -> list[str]: ...

    @property
    def nv(self) -> int: ...

    @property
    def friction(self) -> FrictionModel | None: ...
