"""A Mechanism's lookups by name (private: :class:`~closedchain.model.mechanism.Mechanism`
is the API).

The arm called by a name, its grasp and where its joints sit in q: a base class of
:class:`~closedchain.model.mechanism.Mechanism`, whose fields (``arms``, ``grasps``, the
name index ``_index``) it reads, so that the mechanism's module stays small.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._mechanism_checks import _bad

if TYPE_CHECKING:
    from .mechanism import Arm, Grasp


class _MechanismLookup:
    """Lookups of a :class:`Mechanism`'s arms and grasps by the arm's name."""

    # Mechanism's fields, declared for the type checker (not dataclass fields of this mixin)
    arms: tuple[Arm, ...]
    grasps: tuple[Grasp, ...]
    _index: dict[str, int]

    def arm(self, name: str) -> Arm:
        """The arm called ``name``.

        Parameters
        ----------
        name : str

        Returns
        -------
        Arm

        Raises
        ------
        ParameterError
            No arm of that name (names the arms).
        """
        if name not in self._index:
            _bad("arm", name, f"one of {list(self._index)}")
        return self.arms[self._index[name]]

    def grasp_of(self, arm_name: str) -> Grasp:
        """The grasp of the arm called ``arm_name``.

        Parameters
        ----------
        arm_name : str
            The name of one of the arms (each has one grasp).

        Returns
        -------
        Grasp

        Raises
        ------
        ParameterError
            No arm of that name (names the arms).
        """
        self.arm(arm_name)  # the one-line error of an unknown name
        return next(g for g in self.grasps if g.arm == arm_name)

    def joint_slice(self, arm_name: str) -> slice:
        """Where an arm's joints sit in q (arms in order, base to tip).

        Parameters
        ----------
        arm_name : str

        Returns
        -------
        slice
            Into q (n_q,).
        """
        start = sum(a.joint_count for a in self.arms[: self._index[self.arm(arm_name).name]])
        return slice(start, start + self.arm(arm_name).joint_count)
