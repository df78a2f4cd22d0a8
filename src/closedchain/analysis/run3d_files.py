"""A 3-D run's ``timeseries.csv``, both ways, and :func:`load_run_3d` of a run folder.

``timeseries.csv`` has one row per control sample and these columns (SI units; joints
named ``arm.joint`` in :attr:`~closedchain.model.Mechanism3D.joint_names` order,
internal coordinates by :func:`~closedchain.model.internal3d.internal_names_3d`, world
frame unless said otherwise):

* ``t`` [s];
* ``com.x|y|z``, ``com_d.x|y|z`` [m]: the object's centre of mass and its desired one;
  ``com_rate.*``, ``com_rate_d.*`` [m/s];
* ``quat.x|y|z|w``, ``quat_d.x|y|z|w``: the object's rotation (object to world) and the
  desired one as unit quaternions, scalar last (the project's order);
  ``omega.x|y|z`` [rad/s]: its angular velocity;
* ``chart.x|y|z``, ``chart_d.x|y|z`` [-]: the controller's Gibbs chart of the rotation
  about its reference (tan(phi / 2) times the axis) and the desired one;
* ``theta.<joint>`` [rad], ``theta_dot.<joint>`` [rad/s], ``tau.<joint>`` [N m] (the
  saturated torque state: the applied torque), ``torque_rate.<joint>`` [N m/s] (u);
* ``self_motion.<joint>``, ``self_motion_d.<joint>`` [rad]: the self-motion outputs;
* ``internal.<name>``, ``internal_d.<name>`` [N or N m]: the internal wrench
  coordinates t = E w and their set-point;
* ``wrench.<arm>.fx|fy|fz`` [N] (and ``.mx|my|mz`` [N m] for a rigid grasp): the arm's
  wrench on the object at its grasp point;
* ``closure_error`` [m, or sin of an angle]: the largest grasp pose mismatch;
  ``condition_number`` [-]: cond(Phi).

A run folder holds it with ``metrics.json`` (status, message, failure, metrics) and
``scenario.toml`` (the scenario's document, :func:`~.config3d.scenario_document_3d`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import ConfigError
from ..model.internal3d import internal_names_3d
from ..model.mechanism3d import Mechanism3D
from ..model.urdf import quaternion_matrix
from ..simulation import RunStatus
from ..simulation.limits import Criterion, Failure
from ..simulation.plant3d import SimulationResult3D

__all__ = ["load_run_3d", "read_timeseries_3d", "timeseries_columns_3d", "write_timeseries_3d"]

XYZ = ("x", "y", "z")
QUATERNION = ("x", "y", "z", "w")


def _blocks(mechanism: Mechanism3D, self_motion) -> list[tuple[str, str, tuple]]:
    """(result field, column prefix, components) in column order."""
    joints, internal = mechanism.joint_names, internal_names_3d(mechanism)
    wrench = tuple(
        f"{g.arm}.{c}"
        for g in mechanism.grasps
        for c in ("fx", "fy", "fz", "mx", "my", "mz")[: g.kind.constraints]
    )
    return [
        ("com", "com", XYZ),
        ("com_desired", "com_d", XYZ),
        ("com_rate", "com_rate", XYZ),
        ("com_rate_desired", "com_rate_d", XYZ),
        ("rotation", "quat", QUATERNION),
        ("rotation_desired", "quat_d", QUATERNION),
        ("angular_velocity", "omega", XYZ),
        ("chart", "chart", XYZ),
        ("chart_desired", "chart_d", XYZ),
        ("theta", "theta", joints),
        ("theta_dot", "theta_dot", joints),
        ("torque", "tau", joints),
        ("torque_rate", "torque_rate", joints),
        ("self_motion", "self_motion", tuple(self_motion)),
        ("self_motion_desired", "self_motion_d", tuple(self_motion)),
        ("internal", "internal", internal),
        ("internal_desired", "internal_d", internal),
        ("wrenches", "wrench", wrench),
    ]


def timeseries_columns_3d(mechanism: Mechanism3D, self_motion=()) -> list[str]:
    """The header of ``timeseries.csv`` (the module docstring) for ``mechanism`` and its
    self-motion joints ``self_motion``.

    Parameters
    ----------
    mechanism : Mechanism3D
    self_motion : sequence of str
        ``arm.joint`` names.

    Returns
    -------
    list of str
        ``t``, the blocks' ``prefix.component`` names, ``closure_error``,
        ``condition_number``.
    """
    return (
        ["t"]
        + [f"{prefix}.{c}" for _, prefix, parts in _blocks(mechanism, self_motion) for c in parts]
        + ["closure_error", "condition_number"]
    )


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    if not len(rotations):
        return np.zeros((0, 4))
    return Rotation.from_matrix(rotations).as_quat()  # scalar last: (x, y, z, w)


def write_timeseries_3d(path, result: SimulationResult3D, mechanism: Mechanism3D, self_motion=()) -> None:
    """Write ``result`` as ``timeseries.csv`` at ``path`` (refusing non-finite values).

    Parameters
    ----------
    path : str or Path
        The file to write.
    result : SimulationResult3D
        The run (SI units, rotations written as quaternions (x, y, z, w)).
    mechanism : Mechanism3D
    self_motion : sequence of str
        ``arm.joint`` names.

    Raises
    ------
    ValueError
        A non-finite value (nothing is written).
    """
    columns = [result.time[:, None]]
    for name, _, parts in _blocks(mechanism, self_motion):
        value = getattr(result, name)
        value = _quaternions(value) if name.startswith("rotation") else value
        columns.append(np.reshape(value, (len(result.time), len(parts))))
    columns += [result.closure_error[:, None], result.condition_number[:, None]]
    table = np.hstack(columns)
    if not np.all(np.isfinite(table)):
        raise ValueError("refusing to write non-finite values to timeseries.csv")
    np.savetxt(
        path,
        table,
        delimiter=",",
        fmt="%.12g",
        comments="",
        header=",".join(timeseries_columns_3d(mechanism, self_motion)),
    )


def read_timeseries_3d(
    path,
    mechanism: Mechanism3D,
    self_motion=(),
    *,
    control_period: float,
    status=RunStatus.SUCCESS,
    message: str = "",
    failure=None,
) -> SimulationResult3D:
    """The :class:`SimulationResult3D` of a ``timeseries.csv`` written for ``mechanism``.

    Parameters
    ----------
    path : str or Path
        The file.
    mechanism : Mechanism3D
    self_motion : sequence of str
        ``arm.joint`` names.
    control_period : float
        s.
    status : RunStatus
    message : str
    failure : Failure or None
        The run's outcome (from its metrics).

    Returns
    -------
    SimulationResult3D

    Raises
    ------
    ConfigError
        An unreadable file, or a header that is not this layout's (one line).
    """
    path = Path(path)
    try:
        header = path.read_text(encoding="utf-8").split("\n", 1)[0].strip().split(",")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read it: {error.strerror}") from None
    expected = timeseries_columns_3d(mechanism, self_motion)
    if header != expected:
        wrong = next(
            (f"{a!r} where {b!r} was expected" for a, b in zip(header, expected) if a != b),
            f"{len(header)} columns, expected {len(expected)}",
        )
        raise ConfigError(f"{path}: not the timeseries.csv of this 3-D run ({wrong})")
    table = np.atleast_2d(np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2))
    k = len(table)
    fields, start = {"time": table[:, 0]}, 1
    for name, _, parts in _blocks(mechanism, self_motion):
        block = table[:, start : start + len(parts)]
        start += len(parts)
        fields[name] = (
            np.array([quaternion_matrix(v / np.linalg.norm(v)) for v in block]).reshape(k, 3, 3)
            if name.startswith("rotation")
            else block
        )
    fields["closure_error"], fields["condition_number"] = table[:, start], table[:, start + 1]
    return SimulationResult3D(
        **fields, control_period=control_period, status=status, message=message, failure=failure
    )


def load_run_3d(folder) -> tuple[Mechanism3D, SimulationResult3D]:
    """(mechanism, result) of a 3-D run folder written by ``closedchain simulate``
    (``scenario.toml``, ``timeseries.csv``, ``metrics.json``); one-line ConfigError for a
    folder that is not one.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    mechanism : Mechanism3D
    result : SimulationResult3D

    Raises
    ------
    ConfigError
        A missing file, a bad scenario, metrics or time series (one line).
    """
    from .config3d import load_scenario_3d

    folder = Path(folder)
    for name in ("scenario.toml", "timeseries.csv", "metrics.json"):
        if not (folder / name).is_file():
            raise ConfigError(f"{folder}: not a 3-D run folder (no {name})")
    scenario = load_scenario_3d(folder / "scenario.toml")
    try:
        metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
        failure = metrics.get("failure")
        failure = (
            None
            if failure is None
            else Failure(
                Criterion(failure["criterion"]),
                failure["time_s"],
                failure["value"],
                failure["limit"],
                failure.get("detail", ""),
            )
        )
        status = RunStatus(metrics["status"])
    except (ValueError, KeyError, TypeError) as error:
        raise ConfigError(f"{folder / 'metrics.json'}: not a run's metrics ({error})") from None
    result = read_timeseries_3d(
        folder / "timeseries.csv",
        scenario.mechanism,
        scenario.self_motion,
        control_period=scenario.control_period,
        status=status,
        message=metrics.get("message", ""),
        failure=failure,
    )
    return scenario.mechanism, result
