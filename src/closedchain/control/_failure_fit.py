"""The failure's onset and mode fitted to the observer residual's window (private helper of
:mod:`.failure_detection`).

Under "joint j failed at sample s in mode m" the torque error of joint j is known from the
detector's own commanded torques tau_c: e_i = -tau_c[i, j] (zero) or tau_c[s - 1, j] -
tau_c[i, j] (stuck: held at its value at the failure), 0 before s. The observer passes it
through its lag (``alpha``, the sampled 1 / (1 + s T)), and the residual's change since the
window's first sample is then A_j l_i. The hypothesis (s, m) with the smallest squared
misfit over the window is the detector's onset and mode: it does not need the filtered
residual to have settled (at the alarm it holds only part of a jump), and its torque in the
stuck mode is the commanded one at the onset, not a lagged estimate.
"""

from __future__ import annotations

import numpy as np

MODES = ("zero", "stuck")


def lagged(errors: np.ndarray, alpha: float) -> np.ndarray:
    """The observer's sampled lag of a sequence from a zero state:
    l_i = (1 - alpha) l_{i-1} + alpha e_i.

    Parameters
    ----------
    errors : ndarray, shape (m,)
        e, any unit (the torque errors, N m).
    alpha : float
        The observer's per-sample gain, in (0, 1].

    Returns
    -------
    ndarray, shape (m,)
        l, the units of ``errors``.
    """
    out = np.empty_like(errors)
    state = 0.0
    for i, value in enumerate(errors):
        state += alpha * (value - state)
        out[i] = state
    return out


def fit_onset(
    change: np.ndarray, column: np.ndarray, commanded: np.ndarray, alpha: float
) -> tuple[str, int, float, float]:
    """The best hypothesis "the joint failed at row s in mode m" for a residual's change.

    Each hypothesis's prediction is beta A_j l_i + b i: beta >= 0 a free scale (the plant's
    response to a torque error is the *plant's* A_j, which a mass error scales) and b
    (n_third,) a free drift per sample (a mass error's residual, slowly varying: linear over
    the fit's span).

    Parameters
    ----------
    change : ndarray, shape (m, n_third)
        The observer residual's change from the window's first row (the outputs' units per
        s^2).
    column : ndarray, shape (n_third,)
        A_j, the joint's signature (the outputs' units per s^2 per N m).
    commanded : ndarray, shape (m,)
        The joint's commanded torque at the same samples, N m.
    alpha : float
        The observer's per-sample gain.

    Returns
    -------
    mode : str
        "zero" or "stuck".
    onset : int
        The row index of the first period with the failure (1 ... m - 1).
    torque : float
        The failed joint's torque, N m (0 for "zero").
    misfit : float
        The best fit's residual norm relative to the change's (1).
    """
    rows, size = len(commanded), max(float(np.linalg.norm(change)), 1e-300)
    drift = np.kron(np.arange(rows, dtype=float)[:, None], np.eye(change.shape[1]))
    best = ("zero", 1, 0.0, np.inf)
    for onset in range(1, rows):
        for mode in MODES:
            held = 0.0 if mode == "zero" else float(commanded[onset - 1])
            errors = np.where(np.arange(rows) >= onset, held - commanded, 0.0)
            signature = (lagged(errors, alpha)[:, None] * column[None, :]).ravel()
            design = np.column_stack([signature, drift])
            solution, *_ = np.linalg.lstsq(design, change.ravel(), rcond=None)
            if solution[0] <= 0:  # the signature's sign is the model's
                continue
            misfit = float(np.linalg.norm(design @ solution - change.ravel())) / size
            if misfit < best[3]:
                best = (mode, onset, held, misfit)
    return best
