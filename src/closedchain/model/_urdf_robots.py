"""The robots :mod:`.urdf` knows by name (private; re-exported there): URDFs of the
``example-robot-data`` package and those closedchain ships, and their arms."""

from __future__ import annotations

from importlib import metadata, resources
from pathlib import Path

from ..errors import MissingDependencyError, UrdfError


#: Packaged robots of ``example-robot-data``: name -> path below its ``robots`` folder.
EXAMPLE_ROBOTS = {"panda": "panda_description/urdf/panda.urdf", "ur5": "ur_description/urdf/ur5_robot.urdf"}


def example_robot_urdf(robot: str) -> Path:
    """The path of a URDF shipped by the ``example-robot-data`` package (found through the
    installed distribution, no network).

    Parameters
    ----------
    robot : str
        A name of :data:`EXAMPLE_ROBOTS` ("panda", "ur5") or a path below the package's
        ``robots`` folder.

    Returns
    -------
    Path
        The file.

    Raises
    ------
    MissingDependencyError
        example-robot-data is not installed.
    UrdfError
        No such file in the installed package.
    """
    relative = EXAMPLE_ROBOTS.get(robot, robot)
    try:
        files = metadata.distribution("example-robot-data").files or []
    except metadata.PackageNotFoundError:
        raise MissingDependencyError(
            "example-robot-data is not installed: pip install 'closedchain[urdf]'"
        ) from None
    suffix = "example-robot-data/robots/" + relative
    for file in files:
        if str(file).replace("\\", "/").endswith(suffix):
            path = Path(file.locate())
            if path.is_file():
                return path
    raise UrdfError(
        f"robot {robot!r}: no file robots/{relative} in the installed "
        f"example-robot-data (known names: {', '.join(EXAMPLE_ROBOTS)})"
    )


def panda_arm(*, tip_link: str = "panda_hand", finger_opening: float = 0.0, **options):
    """A Franka Emika Panda (example-robot-data) from ``panda_link0`` to ``tip_link``.

    Parameters
    ----------
    tip_link : str
        ``panda_hand`` by default (the hand and fingers carried as a rigid load).
    finger_opening : float
        The two finger joints are locked at this value each, m (0 to 0.04).
    **options
        The other :class:`UrdfArm` fields (base pose, tip offset, name).

    Returns
    -------
    UrdfArm
        The arm (7 joints).
    """
    from .urdf import UrdfArm  # urdf re-exports this module

    locked = {"panda_finger_joint1": finger_opening, "panda_finger_joint2": finger_opening}
    return UrdfArm(
        str(example_robot_urdf("panda")), "panda_link0", tip_link, locked=tuple(locked.items()), **options
    )


def ur5_arm(*, tip_link: str = "tool0", **options):
    """A Universal Robots UR5 (example-robot-data) from ``base_link`` to ``tip_link``.

    Parameters
    ----------
    tip_link : str
        ``tool0`` by default.
    **options
        The other :class:`UrdfArm` fields.

    Returns
    -------
    UrdfArm
        The arm (6 joints).
    """
    from .urdf import UrdfArm  # urdf re-exports this module

    return UrdfArm(str(example_robot_urdf("ur5")), "base_link", tip_link, **options)


#: Robots whose URDF closedchain ships (package data ``closedchain/robots``): name -> file.
SHIPPED_ROBOTS = {"finger": "finger3.urdf"}


def shipped_urdf(robot: str) -> Path:
    """The path of a URDF shipped with closedchain, found through the installed package
    (``importlib.resources``, no network).

    Parameters
    ----------
    robot : str
        A name of :data:`SHIPPED_ROBOTS` ("finger").

    Returns
    -------
    Path
        The file.

    Raises
    ------
    UrdfError
        An unknown name, or the file is missing from the installation.
    """
    if robot not in SHIPPED_ROBOTS:
        raise UrdfError(
            f"robot {robot!r}: not shipped with closedchain (expected one of {', '.join(SHIPPED_ROBOTS)})"
        )
    path = Path(str(resources.files("closedchain").joinpath("robots", SHIPPED_ROBOTS[robot])))
    if not path.is_file():
        raise UrdfError(f"robot {robot!r}: {path} is missing from the installed closedchain")
    return path


def finger_arm(**options):
    """closedchain's 3-DOF finger (``robots/finger3.urdf``) from ``palm`` to ``fingertip``.

    Abduction, proximal and distal flexion; aluminium capsule links, 78 g moving. The tip is
    the apex of the distal link, 0.108 m above the palm at q = 0, the knuckle 0.09 m out on
    the palm's x axis.

    Parameters
    ----------
    **options
        The other :class:`UrdfArm` fields (base pose: the palm's; tip offset; name).

    Returns
    -------
    UrdfArm
        The finger (3 joints).
    """
    from .urdf import UrdfArm  # urdf re-exports this module

    return UrdfArm(str(shipped_urdf("finger")), "palm", "fingertip", **options)
