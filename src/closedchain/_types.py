"""Type aliases for the arrays that pass between the layers (for the static checker).

One derivation path means a model function is called with numbers (numpy), CasADi
symbols (SX/MX graphs, DM constants) or sympy expressions (the printed-form checks);
these aliases name the three cases in signatures. They are read by mypy only (nothing
here is evaluated at run time: CasADi stays a lazy import).

- :data:`Array`: a float64 numpy array (vectors of shape (n,), matrices (m, n)).
- :data:`Symbolic`: a CasADi SX, MX or DM of the same shapes (column vectors (n, 1)).
- :data:`Vector`: what a model function takes and gives: :data:`Array`, :data:`Symbolic`
  or a sympy Matrix / list of sympy expressions (for the checker ``Any``, see below).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    import casadi

#: A float64 numpy array.
Array: TypeAlias = npt.NDArray[np.float64]
#: A CasADi matrix: SX or MX (symbolic graphs) or DM (numbers).
Symbolic: TypeAlias = "casadi.SX | casadi.MX | casadi.DM"
#: A model function's argument or result: an :data:`Array`, a :data:`Symbolic` or sympy.
#: Spelled ``Any``: the back-end is picked at run time (``_ops.ops_for``) and a function's
#: locals start as floats and become whichever the arguments are, which the union
#: ``Array | Symbolic`` cannot follow (each operation would be checked against all four).
Vector: TypeAlias = Any
#: A numeric array or anything numpy converts to one (a list, a tuple, a scalar).
ArrayLike: TypeAlias = npt.ArrayLike
