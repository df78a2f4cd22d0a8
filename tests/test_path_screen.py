"""The pre-run path screen reads each sample's own matrix out of a CasADi ``map``.

``map`` puts its calls' (r, c) results side by side, [M_0, M_1, ...]; the screen of
:func:`closedchain.analysis.path_checks.check_path` (Phi at rest along the path) and of the
motion arm's reference (its tip Jacobian) used to reshape them in Fortran order, which
interleaves the samples' columns (cond of matrices that exist nowhere on the path: 57
instead of 80 over the circle's reduced Phi, found with the actuator-loss selection).
Each sample is compared here with its own evaluation, one call at a time.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from closedchain.analysis.config import load_scenario
from closedchain.analysis.path_checks import _rest_function, unstack
from closedchain.control.reference import arm_reference_function
from closedchain.model.statics import assemble

SCENARIOS = resources.files("closedchain") / "scenarios"


def test_the_mapped_phi_and_jacobians_are_each_samples_own():
    scenario = load_scenario(SCENARIOS / "paper_circle.toml")
    controller = scenario.controller()
    mechanism = controller.system.mechanism
    times = np.linspace(0.0, 2.0, 7)
    poses = np.array([scenario.trajectory.sample(t).pose_jet(2)[0] for t in times])
    _, phi = _rest_function(controller).map(len(times))(poses.T, np.zeros((0, len(times))))
    jets = np.array([scenario.trajectory.sample(t).pose_jet(2).ravel() for t in times])
    reference = arm_reference_function(mechanism, "left")
    rows, jacobian = reference.map(len(times))(jets.T)
    phi, rows, jacobian = (unstack(m, len(times)) for m in (phi, rows, jacobian))
    assert phi.shape == (7, 4, 4) and rows.shape == (7, 4, 2) and jacobian.shape == (7, 2, 2)
    for k, pose in enumerate(poses):
        q, _ = assemble(mechanism, pose, ())
        own = controller.linearization.Phi(np.concatenate([q, np.zeros(8)]))
        np.testing.assert_allclose(phi[k], own, rtol=0, atol=1e-12)
        own_rows, own_jacobian = (np.asarray(v) for v in reference(jets[k]))
        np.testing.assert_allclose(rows[k], own_rows, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacobian[k], own_jacobian, rtol=0, atol=1e-12)
