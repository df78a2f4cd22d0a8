"""The loops' designed responses measured in a run (private: :mod:`.claims` is the API and
re-exports these names).

Claims C-3 and C-4 of :mod:`.claims` compare a run with the outer loop's design: the
force error's per-sample ratio against a first-order loop through a zero-order hold, and
the joint errors against the designed third-order response. Units: m, s, rad.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ...control.outer_loop import TRIPLE_INTEGRATOR_A, TRIPLE_INTEGRATOR_B

__all__: list[str] = []


def force_step_ratio(run, samples: int = 5) -> float:
    """Geometric-mean ratio |e_F(t_k+1)| / |e_F(t_k)| over the first ``samples`` control periods.

    A first-order loop ``e_F' = -k_F e_F`` closed through a zero-order hold of
    period h gives exactly ``1 - k_F h`` per sample (0.7 for the paper's 300 1/s
    and 1 ms).

    Parameters
    ----------
    run : ScenarioRun
        A run whose force error starts away from zero.
    samples : int
        Control periods.

    Returns
    -------
    float
        The per-sample ratio (dimensionless).
    """
    error = run.result.force_error[: samples + 1]
    return float((error[-1] / error[0]) ** (1.0 / samples))


def third_order_deviation(run, duration: float = 1.0) -> float:
    """Relative RMS deviation of the joint errors from the designed third-order response.

    The linear error system e''' = -k2 e'' - k1 e' - k0 e is solved from the
    run's initial errors (the plant starts at rest in equilibrium, so e'(0) =
    theta_d'(0) and e''(0) = theta_d''(0)); the result is
    ||e_sim - e_linear|| / ||e_linear|| over the first ``duration`` s.

    Parameters
    ----------
    run : ScenarioRun
        A five-bar run (the left arm's two joints are the outputs).
    duration : float
        s.

    Returns
    -------
    float
        The relative deviation (dimensionless).
    """
    scenario, result = run.scenario, run.result
    _, controller = scenario.build()
    gains = controller.outer_loop.position_gains
    closed = TRIPLE_INTEGRATOR_A - TRIPLE_INTEGRATOR_B @ gains[None, :]
    reference0 = controller.reference.sample(0.0).third
    initial = np.array([reference0[0] - result.theta[0, :2], reference0[1], reference0[2]])
    mask = result.time <= duration
    simulated, linear = [], []
    for t, theta in zip(result.time[mask], result.theta[mask, :2]):
        reference = controller.reference.sample(t).third
        simulated.append(reference[0] - theta)
        linear.append((scipy.linalg.expm(closed * t) @ initial)[0])
    sim, lin = np.array(simulated), np.array(linear)
    return float(np.linalg.norm(sim - lin) / np.linalg.norm(lin))
