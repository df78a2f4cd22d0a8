"""The pre-run cond(Phi) check along a 3-D desired path (analysis.path_checks3d).

On the UR5 box circle shortened to 0.05 s: the mapped check's cond(Phi) at rest equals the
controller's own (its linearization's FastFunction at one state, the path the run takes)
at every sample, to rounding (cond ~150: SVD's relative error ~cond eps = 3e-14; 1e-9
leaves margin); it does not depend on the torque state (Phi = d(y'', t)/d tau, the
torque entering affinely); and a limit the path crosses is one line naming the first
sample time over it and the outputs losing rank.
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.config3d import load_scenario_3d
from closedchain.analysis.path_checks3d import check_conditioning_3d, check_scenario_3d
from closedchain.control.controller import condition_number, rank_loss
from closedchain.errors import SingularConfigurationError

UR5 = resources.files("closedchain") / "scenarios" / "ur5_box_circle.toml"


@pytest.fixture(scope="module")
def checked():
    scenario = dataclasses.replace(load_scenario_3d(UR5), duration=0.05)
    return scenario, check_scenario_3d(scenario)


def test_the_path_check_gives_the_controllers_cond_phi_at_rest(checked):
    scenario, path = checked
    controller = scenario.controller()
    n = scenario.mechanism.joint_count
    assert path.condition is not None and len(path.condition) == len(path.time) == 51
    for k in (0, 25, 50):
        state = np.concatenate([path.q[k], np.zeros(n), path.tau[k]])
        own = condition_number(controller.linearization.Phi(state))
        assert path.condition[k] == pytest.approx(own, rel=1e-9)
    unloaded = check_conditioning_3d(controller, path.q, np.zeros_like(path.tau), path.time)
    np.testing.assert_allclose(unloaded, path.condition, rtol=1e-9)
    assert np.all(path.condition < controller.cond_limit)


def test_a_limit_the_path_crosses_is_one_line_naming_time_and_outputs(checked):
    scenario, path = checked
    controller = scenario.controller()
    limit = float(np.median(path.condition))  # crossed somewhere along the path
    first = int(np.flatnonzero(path.condition >= limit)[0])
    with pytest.raises(SingularConfigurationError) as error:
        check_conditioning_3d(controller, path.q, path.tau, path.time, cond_limit=limit)
    text = str(error.value)
    n = scenario.mechanism.joint_count
    phi = controller.linearization.Phi(np.concatenate([path.q[first], np.zeros(n), path.tau[first]]))
    names = rank_loss(phi, [c.name for c in controller.system.channels])
    assert "\n" not in text and names
    assert text.startswith(f"desired path at t = {path.time[first]:.6g} s: cond(Phi) at rest")
    assert f"outputs losing rank: {', '.join(names)}" in text
