"""Friction presets: published or thesis values, each tied to the robot it was identified on
and that robot's default; :func:`load_friction` turns any friction spec into a model."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.friction.law import CoulombViscous, FrictionModel, friction_from_dict
from forceobs.friction.models import GazSigmoid, fit_coulomb_viscous
from forceobs.io.files import read_json_object

if TYPE_CHECKING:
    from forceobs.friction.joints import RobotJoints as Robot


def _uniform(fc: float, fv: float, velocity_scale: float = 0.0
             ) -> Callable[[Robot], FrictionModel]:
    def make(robot: Robot) -> FrictionModel:
        return CoulombViscous(robot.dof_names, np.full(robot.nv, fc), np.full(robot.nv, fv),
                              velocity_scale=velocity_scale)
    return make


#: Named presets: ``name -> factory(robot)``. Sources are in docs/friction.md.
PRESETS: dict[str, Callable[[Robot], FrictionModel]] = {
    # thesis 001, sec. 3.1.4: Coulomb 3 N m and viscous 3 N m s/rad on every joint. The sign is
    # smoothed over 0.01 rad/s: with an exact sign a joint that sticks between two 1 ms samples
    # holds any friction in [-Fc, Fc], which no sampled observer can see (docs/friction.md).
    "ulna7": _uniform(3.0, 3.0, velocity_scale=0.01),
    "ulna7-exact": _uniform(3.0, 3.0),
    "none": _uniform(0.0, 0.0),
}

#: The robots each preset was identified on or written for (loaded with them by default, see
#: their description files in ``robots/``); an empty tuple: any robot. Loading a preset on
#: another robot warns (``forceobs.ForceobsWarning``): its kinematics and drives differ.
PRESET_ROBOTS: dict[str, tuple[str, ...]] = {
    "ulna7": ("ulna7", "ulna7_flange"),
    "ulna7-exact": ("ulna7", "ulna7_flange"),
    "none": (),
}


#: Gaz et al., RA-L 2019, Table of friction parameters, joints 1..7 of the Panda.
GAZ_PANDA_2019 = {
    "phi1": (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489),
    "phi2": (5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336),
    "phi3": (0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526),
}
PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
#: Panda joint velocity limits in rad/s (the range over which the "panda" preset is fitted).
PANDA_VELOCITY_LIMITS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)

#: UR10e values published with the dynamic_calibration project (``pi_frcn`` of
#: UR10E_parameters.txt: Fv, Fc, F0 per joint), identified with the rigid-body parameters and
#: rotor inertias of robots/ur10e/ur10e.toml.
UR10E_DYNAMIC_CALIBRATION = {
    "Fv": (21.2560035178975, 20.2209078488147, 10.3777424977617, 3.57505079619634,
           2.49090134851989, 3.02555317117942),
    "Fc": (12.5483919746119, 13.2656448586672, 4.99431320112810, 1.99785409182665,
           2.69046065664555, 2.29785428883088),
    "F0": (0.196127531079290, -0.753542068699768, 0.197915175643975, 0.0548203669462869,
           -0.00961090201631413, 0.0425285989157143),
}
UR_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
             "wrist_2_joint", "wrist_3_joint")


def _matching_names(robot: Robot, names: Sequence[str], preset: str) -> list[str]:
    """The robot's DoF names if they match ``names`` (also with a prefix like ``ur10e_``)."""
    dof = robot.dof_names
    if len(dof) == len(names) and all(d == n or d.endswith("_" + n)
                                      for d, n in zip(dof, names, strict=True)):
        return list(dof)
    raise InvalidParameter("friction", preset,
                           f"is for joints {list(names)}; robot {robot.name!r} has {dof}. "
                           "Identify its friction with `forceobs identify` instead")


def panda_gaz2019(robot: Robot | None = None) -> GazSigmoid:
    """The Gaz et al. 2019 sigmoid friction of the Panda (exact published values)."""
    names = list(PANDA_JOINTS) if robot is None else \
        _matching_names(robot, PANDA_JOINTS, "panda-gaz2019")
    return GazSigmoid(names, *(np.array(GAZ_PANDA_2019[k]) for k in ("phi1", "phi2", "phi3")))


def panda_coulomb_viscous(robot: Robot | None = None) -> CoulombViscous:
    """Coulomb-viscous-offset least-squares fit of the Gaz 2019 curves over the velocity limits.

    Fitted on ``0.005 <= |qd| <= v_limit`` (uniform grid), ``Fc, Fv >= 0``: see docs/friction.md.
    """
    return fit_coulomb_viscous(panda_gaz2019(robot), np.array(PANDA_VELOCITY_LIMITS),
                               v_min=0.005)


def ur10e_dynamic_calibration(robot: Robot | None = None) -> CoulombViscous:
    """UR10e Coulomb, viscous and offset values of the dynamic_calibration project."""
    names = list(UR_JOINTS) if robot is None else _matching_names(robot, UR_JOINTS, "ur10e")
    d = UR10E_DYNAMIC_CALIBRATION
    return CoulombViscous(names, np.array(d["Fc"]), np.array(d["Fv"]), np.array(d["F0"]))



# Gaz et al. identified the Panda without its hand; the hand does not change the joints' friction
PRESET_ROBOTS["panda-gaz2019"] = ("panda-nohand", "panda")
PRESET_ROBOTS["panda"] = ("panda-nohand", "panda")
# dynamic_calibration's UR10e (not example-robot-data's UR10: other kinematics and drives)
PRESET_ROBOTS["ur10e"] = ("ur10e",)


PRESETS["panda-gaz2019"] = panda_gaz2019
PRESETS["panda"] = panda_coulomb_viscous
PRESETS["ur10e"] = ur10e_dynamic_calibration


def load_friction(spec: str | Path | dict | FrictionModel | None, robot: Robot, *,
                  check_robot: bool = True) -> FrictionModel | None:
    """Friction for ``robot`` from a preset name, a JSON path, a dictionary or a model;
    ``"robot"`` is the robot's own friction (its preset, or ``None``).

    A preset meant for another robot (:data:`PRESET_ROBOTS`), or a file that `forceobs
    identify` wrote for another robot (its ``identification.settings.robot``), is loaded with
    a :class:`~forceobs.errors.ForceobsWarning` unless ``check_robot`` is false.

    Raises:
        InvalidParameter: Neither a preset nor an existing JSON file; lists the presets.
        ForceobsError: The file is not valid JSON or misses joints of the robot.
    """
    if spec is None or isinstance(spec, FrictionModel):
        return spec
    if isinstance(spec, str) and spec == "robot":
        return robot.friction
    if isinstance(spec, dict):
        return friction_from_dict(spec, robot.dof_names)
    key = str(spec)
    if key in PRESETS:
        owners = PRESET_ROBOTS.get(key, ())
        if check_robot and owners and robot.name not in owners:
            import warnings

            from forceobs.errors import ForceobsWarning

            warnings.warn(f"friction preset {key!r} belongs to robot {owners[0]!r}, not "
                          f"{robot.name!r}: its kinematics and drives differ; identify this "
                          "robot's friction with `forceobs identify`", ForceobsWarning,
                          stacklevel=2)
        return PRESETS[key](robot)
    path = Path(key).expanduser()
    if not path.is_file():
        raise InvalidParameter("friction", key, f"not a file; use a JSON file or a preset "
                                                f"({', '.join(sorted(PRESETS))})")
    data = read_json_object(path, "friction file")
    try:
        model = friction_from_dict(data, robot.dof_names)
    except ForceobsError as exc:
        raise ForceobsError(f"{path}: {exc}") from None
    ident = data.get("identification")
    settings = ident.get("settings") if isinstance(ident, dict) else None
    owner = settings.get("robot") if isinstance(settings, dict) else None
    if check_robot and isinstance(owner, str) and owner != robot.name:
        import warnings

        from forceobs.errors import ForceobsWarning

        warnings.warn(f"friction file {str(path)!r} was identified on robot {owner!r}, not "
                      f"{robot.name!r} (the joint names match, the drives may not); identify "
                      "this robot's friction with `forceobs identify`", ForceobsWarning,
                      stacklevel=2)
    return model
