"""The compiled control law, step and closed loop agree with the numpy reference.

The reference is :class:`TrajectoryForceController` (its Lie derivatives evaluated by
CasADi's virtual machine, the outer loop and ``np.linalg.solve`` in numpy) and
:func:`closedchain.simulate` on a :class:`ReducedPlant`. The compiled path is generated C
from the SAME symbolic graphs, in a different but equivalent arithmetic: the graph rewrites
of :func:`optimize` (sin/cos of acos/atan2 made algebraic, shared reciprocals, commutative
operand order), a Householder solve instead of LAPACK's LU and, with -march=native, FMA
contraction. Each changes a result by a few roundings times the conditioning of Phi, so
the differences are ~cond(Phi) * 1e-16; the random states below keep cond(Phi) < 1e5 (it
is large for the rigid-object chains mostly because Phi's rows mix m and N), i.e.
differences up to ~1e-11, measured ~1e-13. The law's tolerance 1e-9 (relative, vector
norm) leaves a margin of 100 at the worst state while a real defect (a wrong sign, a
missed clip, a wrong mass, a wrong angle branch) shows at 1e-3 or more.

Compilation dominates the cost of this file, so every C library is built once per
mechanism (module fixtures and the in-process cache), at ``-O0`` unless
``$CLOSEDCHAIN_CFLAGS`` says otherwise (numerically the same code; -O2 compiles the large
chains' steps 4x slower on 2 cores), into ``$CLOSEDCHAIN_CACHE_DIR`` or a fresh folder;
one test builds the paper's loop with the production flags (:data:`DEFAULT_FLAGS`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import warnings
from importlib import resources

import casadi as ca
import numpy as np
import pytest

from _mechanisms import CASES
from closedchain import ConstantForce, ReducedPlant, TrajectoryForceController, simulate
from closedchain.analysis.config import is_3d_document, load_scenario
from closedchain.control.compiled import _codegen
from closedchain.control.compiled import (
    DEFAULT_FLAGS,
    CompilationWarning,
    CompiledController,
    CompiledLaw,
    Scan,
    build_library,
    compiler_info,
    law_function,
    operation_count,
    optimize,
    simplify_trigonometry,
)
from closedchain.control.controller import condition_number
from closedchain.control.reference import ChannelReference
from closedchain.errors import ParameterError, ShapeError, SingularConfigurationError, UnreachableError
from closedchain.model.closure import Chart, pose_from_joints
from closedchain.model.statics import assemble
from closedchain.simulation.compiled_loop import CompiledClosedLoop, simulate_compiled
from closedchain.simulation.compiled_checks import limit_failure
from closedchain.simulation.compiled_step import StepLayout, compiled_start, start_function, step_function
from closedchain.simulation.limits import RunLimits
from closedchain.simulation.simulate import start_state
from closedchain.trajectories import Hold, Line

RTOL = 1e-9  # compiled law vs numpy law (module docstring)
RTOL_LOOP = 1e-10  # compiled loop vs simulate, largest deviation / largest value
RTOL_SAME = 1e-12  # two evaluations of one graph (rewritten or not, C or VM)
COND_MAX = 1e5  # random states with a worse cond(Phi) are skipped
FAILURE_TAIL = 5  # samples before a failure left out of the array comparison
SCENARIOS = sorted(
    p.name[:-5]
    for p in (resources.files("closedchain") / "scenarios").iterdir()
    if p.name.endswith(".toml")  # an actuator failure: not compiled (refused)
    and "[actuator_failure]" not in p.read_text()
    and not is_3d_document(tomllib.loads(p.read_text()))
)  # planar only


from _compile_env import compile_settings  # noqa: E402,F401  (autouse: -O0, shared cache)


# ------------------------------------------------------------------ mechanisms and states
def _case_controller(name):
    mechanism, s0 = CASES[name][0](), CASES[name][1]
    chart = Chart(mechanism)
    q, pose = chart.configuration(s0)
    controller = TrajectoryForceController(
        mechanism,
        Hold(tuple(float(v) for v in pose[0:2])),
        force_setpoint=ConstantForce(tuple([0.0] * mechanism.internal_count)),
        self_motion_setpoint=[q[mechanism.joint_index(j)] for j in mechanism.self_motion] or None,
    )
    return mechanism, s0, controller


def _scenario_controller(name):
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
    plant, controller = scenario.build()
    mechanism = controller.system.mechanism
    q, pose = assemble(mechanism, scenario.initial_position, scenario.initial_self_motion)
    s0 = np.array(Chart(mechanism).from_configuration(list(q), list(pose)))
    return mechanism, s0, controller


_CONTROLLERS: dict = {}


def controller_of(kind, name):
    """(mechanism, chart point s0, controller) of a CASES entry or a shipped scenario."""
    if (kind, name) not in _CONTROLLERS:
        _CONTROLLERS[kind, name] = (_case_controller if kind == "case" else _scenario_controller)(name)
    return _CONTROLLERS[kind, name]


def _length_scale(mechanism) -> float:
    return min(arm.reach for arm in mechanism.arms)


def random_states(mechanism, s0, controller, rng, n):
    """n (x, reference vector, ChannelReference, cond(Phi)) near the chart point s0: chart
    coordinates perturbed (2 % of the shortest arm's reach, 0.05 rad), random rates and
    torques, desired outputs near the state's outputs, random derivatives and set-points;
    states with cond(Phi) >= COND_MAX skipped."""
    chart, system = Chart(mechanism), controller.system
    length = _length_scale(mechanism)
    scale = np.array([0.02 * length if c in ("x", "y") else 0.05 for c in chart.names])
    torque = 5.0 * length
    layout = controller.linearization.layout
    out = []
    while len(out) < n:
        s = s0 + rng.normal(scale=scale)
        try:
            q, pose = chart.configuration(s)
        except UnreachableError:
            continue
        q_dot, _ = chart.rates(q, pose, rng.normal(scale=10.0 * scale))
        x = np.concatenate([q, np.asarray(q_dot, float), rng.normal(scale=torque, size=len(q))])
        phi, _, z = controller.linearization.evaluate(x)
        cond = condition_number(phi)
        if not cond < COND_MAX:
            continue
        third = np.vstack(
            [
                z[layout.third[:, 0]] + rng.normal(scale=0.01, size=len(system.third_order)),
                rng.normal(size=(3, len(system.third_order))),
            ]
        )
        internal = rng.normal(scale=torque, size=(2, len(system.internal)))
        reference = ChannelReference(third, internal, sample=None)
        out.append((x, reference.vector(), reference, cond))
    return out


def _relative(actual, expected, scale: float = 0.0) -> float:
    """Largest deviation over the largest value (or ``scale`` where that is larger)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    return float(
        np.max(np.abs(actual - expected), initial=0.0)
        / max(np.max(np.abs(expected), initial=0.0), scale, 1e-300)
    )


#: dual_arm_box_friction has dual_arm_box's mechanism, outputs and gains: the same law (its
#: online set-point is a reference input; the compiled loop below runs it).
LAW_CASES = [("case", name) for name in sorted(CASES)] + [
    ("scenario", n) for n in SCENARIOS if n != "dual_arm_box_friction"
]


# ------------------------------------------------------------------ the law
@pytest.mark.parametrize("kind, name", LAW_CASES, ids=[f"{k}-{n}" for k, n in LAW_CASES])
def test_law_matches_reference_at_random_states(kind, name):
    mechanism, s0, controller = controller_of(kind, name)
    law = CompiledLaw(controller)
    assert law.kind == "c-extension", law.library.message
    n = mechanism.joint_count
    worst = 0.0
    for x, vector, reference, cond in random_states(mechanism, s0, controller, np.random.default_rng(11), 25):
        phi, drift, z = controller.linearization.evaluate(x)
        expected, _ = controller.law(x, reference, phi, drift, z)
        u, cond_phi = law.evaluate(x, vector)
        worst = max(worst, np.linalg.norm(u - expected) / np.linalg.norm(expected))
        np.testing.assert_array_equal(law(x, vector), u)
        # cond_2 <= ||Phi||_F ||Phi^-1||_F <= n cond_2
        assert cond * (1 - RTOL) <= cond_phi <= n * cond * (1 + RTOL)
    assert worst <= RTOL, worst


def test_singular_state_raises_like_the_reference():
    mechanism, _, controller = controller_of("case", "five_bar")
    law = CompiledLaw(controller)
    q = np.array(Chart(mechanism).configuration([1.0, 1e-7])[0])  # left elbow stretched
    x = np.concatenate([q, np.zeros(4), np.ones(4)])
    vector = np.zeros(law.reference_size)
    phi, _, _ = controller.linearization.evaluate(x)
    with pytest.raises(SingularConfigurationError) as expected:
        controller.check_conditioning(0.0, x, phi)
    with pytest.raises(SingularConfigurationError) as raised:
        law(x, vector)
    assert str(raised.value) == str(expected.value)
    with pytest.raises(ShapeError):
        law(np.zeros(11), vector)
    with pytest.raises(ShapeError):
        law(x, np.zeros(law.reference_size + 1))


@pytest.mark.parametrize("name", ["paper_circle", "dual_arm_box"])
def test_compiled_controller_is_a_drop_in(name):
    mechanism, s0, controller = controller_of("scenario", name)
    twin = CompiledController.from_controller(controller)
    rng = np.random.default_rng(8)
    for t, (x, _, _, _) in zip(np.linspace(0, 1, 8), random_states(mechanism, s0, controller, rng, 8)):
        expected = controller(t, x)
        assert np.linalg.norm(twin(t, x) - expected) <= RTOL * np.linalg.norm(expected)
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
    plant, _ = scenario.build()
    kwargs = dict(
        initial_position=scenario.initial_position, duration=0.05, control_period=scenario.control_period
    )
    runs = [simulate(plant, c, **kwargs) for c in (controller, twin)]
    for field in ("pose", "torque", "torque_rate", "internal"):
        assert _relative(getattr(runs[1], field), getattr(runs[0], field)) <= RTOL, field


# ------------------------------------------------------------------ graph rewriting
def test_reference_table_width_is_the_laws_reference_size(monkeypatch):
    """reference_table's default width comes from reference_size (the one place of
    4 n_third + 2 n_int), which for every mechanism is that count and the length of the
    reference generator's own vector."""
    from closedchain.control.compiled import reference_size
    from closedchain.simulation import compiled_loop

    asked = []
    monkeypatch.setattr(compiled_loop, "reference_size", lambda c: asked.append(c) or reference_size(c))
    for name in sorted(CASES):
        _, _, controller = controller_of("case", name)
        references, _, _, error = compiled_loop.reference_table(controller, [0.0, 0.01])
        system = controller.system
        width = 4 * len(system.third_order) + 2 * len(system.internal)
        assert error is None and asked[-1] is controller, name
        assert references.shape == (2, width) == (2, len(controller.reference.sample(0.0).vector())), name


def test_rewrites_keep_values_and_remove_the_closure_angles():
    """optimize: same values (each rule an identity, rounding only); the plant's closure
    angles (acos, atan2 of the right arm's inverse kinematics at each of the 16 RK4 stages)
    leave the step, except the three that the observed joint angles q themselves need;
    the law's 47 divisions share 9 denominators (a reciprocal each); the box's law merges
    commuted products."""
    mechanism, s0, controller = controller_of("case", "five_bar")
    plant = ReducedPlant(mechanism, torque_limit=150.0)
    plain, simple = step_function(plant, controller, simplify=False), step_function(plant, controller)
    before, after = operation_count(plain)["by_op"], operation_count(simple)["by_op"]
    assert (before["ACOS"], before["ATAN2"]) == (16, 32)
    assert (after["ACOS"], after["ATAN2"]) == (1, 2)
    assert after["SIN"] + after["COS"] < before["SIN"] + before["COS"]
    layout, rng = StepLayout.of(plant), np.random.default_rng(5)
    for x, vector, _, _ in random_states(mechanism, s0, controller, rng, 10):
        chart_state = np.concatenate([x[0:2], x[4:6], x[8:12]])  # the left arm is the chart
        p = layout.parameters_of(10.0, 1e-3, rng.normal(scale=1e-3, size=8), gains=controller.gains)[0]
        for a, b in zip(plain(chart_state, vector, p), simple(chart_state, vector, p)):
            assert _relative(b, a) <= RTOL_SAME
    law_plain, law_simple = law_function(controller, simplify=False), law_function(controller)
    assert operation_count(law_simple)["division"] < operation_count(law_plain)["division"] / 3
    for x, vector, _, _ in random_states(mechanism, s0, controller, rng, 10):
        for a, b in zip(law_plain(x, vector), law_simple(x, vector)):
            assert _relative(b, a) <= RTOL_SAME
    _, _, box = controller_of("case", "dual_arm_box")
    box_law = law_function(box, simplify=False)
    assert (
        operation_count(optimize(box_law))["arithmetic"]
        < operation_count(optimize(box_law, ("trig", "reciprocals")))["arithmetic"]
    )


def test_trig_rule_identities():
    """Each trig rule on a small graph, numerically (including the angle sums and signs)."""
    c, y, x = ca.SX.sym("c"), ca.SX.sym("y"), ca.SX.sym("x")
    a, b = ca.acos(c), ca.atan2(y, x)
    exprs = ca.vertcat(
        ca.sin(a),
        ca.cos(a),
        ca.sin(b),
        ca.cos(b),
        ca.sin(a + b),
        ca.cos(a - b),
        ca.sin(-a),
        ca.cos(-1.0 * b),
        ca.sin(x),
    )
    plain = ca.Function("f", [c, y, x], [exprs])
    simple = simplify_trigonometry(plain)
    ops = operation_count(simple)["by_op"]
    assert ops.get("SIN", 0) == 1 and "COS" not in ops and "ACOS" not in ops  # only sin(x)
    for values in ((0.3, 0.5, -1.2), (-0.9, -2.0, 0.1), (0.99, 1e-3, 3.0)):
        np.testing.assert_allclose(
            np.asarray(simple(*values)).ravel(), np.asarray(plain(*values)).ravel(), rtol=1e-14, atol=1e-15
        )
    with pytest.raises(ValueError, match="unknown rules"):
        optimize(plain, ("fast",))


# ------------------------------------------------------------------ scans and libraries
def _toy():
    x, r, p = ca.SX.sym("x", 2), ca.SX.sym("r", 3), ca.SX.sym("p")
    return ca.Function("toy", [x, r, p], [0.9 * x + r[0:2] * p, ca.sin(x[0]) * r[2], ca.vertcat(x[1], r[1])])


@pytest.mark.parametrize("backend", ["c", "vm"])
def test_scan_is_mapaccum_and_fold_of_any_length(backend, tmp_path):
    toy = _toy()
    library = build_library(
        [toy],
        backend=backend,
        directory=tmp_path,
        scans=[Scan("every", "toy"), Scan("last", "toy", keep=False)],
    )
    rng = np.random.default_rng(0)
    x0 = np.array([1.0, -2.0])
    for n in (1, 2, 7):
        r, p = rng.normal(size=(n, 3)), rng.normal(size=(n, 1))
        expected = toy.mapaccum(n)(x0, r.T, p.T)
        got = library.fast["every"](x0, r, p)
        for a, b in zip(got, expected):
            np.testing.assert_allclose(a, np.asarray(b).T, rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(library.fast["last"](x0, r, p), got[0][-1], rtol=1e-15)
    assert [a.shape for a in library.fast["every"](x0, np.zeros((0, 3)), np.zeros((0, 1)))] == [
        (0, 2),
        (0, 1),
        (0, 2),
    ]
    np.testing.assert_array_equal(library.fast["last"](x0, np.zeros((0, 3)), np.zeros((0, 1))), x0)
    with pytest.raises(ShapeError):
        library.fast["every"](x0, np.zeros((3, 3)), np.zeros((2, 1)))


@pytest.mark.parametrize("flags", [["-O0"], ["-O2", "-march=native"]])
def test_inlined_fmax_fmin_keep_c99_semantics(flags, tmp_path):
    """The generated fmax/fmin bodies are comparisons (no libm call) that still return the
    other operand for a NaN (C99 7.12.12.2-3, as numpy's fmax/fmin), at -O0 and at the
    default flags; zeros compare equal whichever sign comes back (C99 leaves it open)."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    function = ca.Function("minmax", [x, y], [ca.fmax(x, y), ca.fmin(x, y)])
    library = build_library([function], backend="c", directory=tmp_path, flags=flags)
    assert "C99 fmax, inlined" in library.path.with_suffix(".c").read_text()
    values = [np.nan, np.inf, -np.inf, 0.0, -0.0, 1.5, -2.0, 1e-308, 5e-324]
    for a in values:
        for b in values:
            got_max, got_min = (float(v) for v in library.fast["minmax"](np.array([a]), np.array([b])))
            for got, expected in ((got_max, np.fmax(a, b)), (got_min, np.fmin(a, b))):
                assert got == expected or (np.isnan(got) and np.isnan(expected)), (a, b, got)


def test_library_cache_and_compiler_info(tmp_path, monkeypatch):
    info = compiler_info()
    assert set(info) == {"compiler", "version", "flags", "cpu"} and info["compiler"]
    assert info["flags"] == os.environ["CLOSEDCHAIN_CFLAGS"].split()
    monkeypatch.setattr(_codegen, "_LOADED", {})
    first = build_library([_toy()], directory=tmp_path)
    assert not first.cached and first.compile_seconds > 0
    assert build_library([_toy()], directory=tmp_path) is first  # in this process
    monkeypatch.setattr(_codegen, "_LOADED", {})
    again = build_library([_toy()], directory=tmp_path)
    assert again.cached and again.compile_seconds == 0.0  # from the disk cache


def test_vm_fallback_gives_the_same_numbers():
    mechanism, s0, controller = controller_of("case", "dual_arm_box")
    c_law, vm_law = CompiledLaw(controller), CompiledLaw(controller, backend="vm")
    assert (c_law.kind, vm_law.kind) == ("c-extension", "vm")
    for x, vector, _, _ in random_states(mechanism, s0, controller, np.random.default_rng(2), 10):
        for a, b in zip(c_law.evaluate(x, vector), vm_law.evaluate(x, vector)):
            assert _relative(a, b) <= RTOL_SAME
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "paper_line.toml")
    plant, line = scenario.build()
    runs = [
        CompiledClosedLoop(plant, line, backend=backend).simulate(
            initial_position=scenario.initial_position, duration=0.1
        )
        for backend in ("c", "vm")
    ]
    for field in ("pose", "torque", "torque_rate", "wrenches", "internal"):
        assert _relative(getattr(runs[1], field), getattr(runs[0], field)) <= RTOL_SAME, field


def test_no_compiler_falls_back_with_a_warning(monkeypatch):
    _, _, controller = controller_of("case", "five_bar")
    monkeypatch.setattr(_codegen, "_compiler", lambda: None)
    monkeypatch.setattr(_codegen, "_LOADED", {})
    with pytest.warns(CompilationWarning, match="no C compiler"):
        law = CompiledLaw(controller)
    assert law.kind == "vm"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(RuntimeError, match="no C compiler"):
            CompiledLaw(controller, backend="c")


# ------------------------------------------------------------------ the start
@pytest.mark.parametrize("name", sorted(CASES))
def test_start_state_matches_reference(name):
    """The compiled equilibrium start (chart state at rest, static torques) against
    :func:`start_state` at random poses near the case's start, and its errors."""
    mechanism, s0, controller = controller_of("case", name)
    plant = ReducedPlant(mechanism, torque_limit=1e6)
    start = build_library([start_function(plant, controller)]).fast["start"]
    rng = np.random.default_rng(4)
    force = rng.normal(size=mechanism.internal_count)
    forced = dataclasses.replace(controller, force_setpoint=ConstantForce(tuple(force)))
    checked = 0
    for x, _, _, _ in random_states(mechanism, s0, controller, rng, 6):
        q = list(x[0 : mechanism.joint_count])
        pose = np.array(pose_from_joints(mechanism, q), float)
        motion = [q[mechanism.joint_index(j)] for j in mechanism.self_motion]
        got = compiled_start(start, plant, lambda: forced, pose, motion, force)
        reference = plant.reset(*start_state(plant, forced, pose, self_motion=motion))
        expected = np.concatenate([reference.state, reference.tau])
        assert _relative(got, expected) <= RTOL
        checked += 1
    assert checked == 6
    far = np.zeros(mechanism.object.pose_size)
    far[0:2] = 9.0 * _length_scale(mechanism)
    with pytest.raises(UnreachableError) as expected:
        start_state(plant, forced, far, self_motion=motion)
    with pytest.raises(UnreachableError) as raised:
        compiled_start(start, plant, lambda: forced, far, motion, force)
    assert str(raised.value) == str(expected.value)
    # compiled_start runs the numpy reachability check only where the compiled start is
    # not finite and well conditioned: at poses spread over and beyond the workspace
    # (most unreachable, some just outside the reach), it must raise exactly where the
    # reference does, with its message
    unreachable = 0
    for _ in range(60):
        pose = np.array(pose_from_joints(mechanism, q), float)
        pose[0:2] += rng.normal(scale=1.2 * _length_scale(mechanism), size=2)
        try:
            start_state(plant, forced, pose, self_motion=motion)
        except UnreachableError as error:
            unreachable += 1
            with pytest.raises(UnreachableError) as raised:
                compiled_start(start, plant, lambda: forced, pose, motion, force)
            assert str(raised.value) == str(error)
        except (SingularConfigurationError, ParameterError):
            pass  # singular statics or torques over the limit: the reference path decides
    assert unreachable >= 10


def test_a_start_inside_the_reach_margin_is_unreachable_as_in_the_reference():
    """(1 - 1e-13) of the reach from the left base: inside the numeric reach margin (1e-12
    of the reach) the compiled inverse kinematics is finite (cond ~4e7), but the start is
    as unreachable as in :func:`start_state`, with its one line."""
    mechanism, _, controller = controller_of("case", "five_bar")
    plant = ReducedPlant(mechanism, torque_limit=1e6)
    start = build_library([start_function(plant, controller)]).fast["start"]
    direction = np.array([0.3, 1.0]) / np.linalg.norm([0.3, 1.0])
    pose = direction * 2.0 * (1.0 - 1e-13)  # the five-bar's arms reach 2 m
    force = np.zeros(mechanism.internal_count)
    with pytest.raises(UnreachableError) as expected:
        start_state(plant, controller, pose)
    with pytest.raises(UnreachableError) as raised:
        compiled_start(start, plant, lambda: controller, pose, [], force)
    assert str(raised.value) == str(expected.value)


# ------------------------------------------------------------------ the closed loop
def _scenario(name, **changes):
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
    return dataclasses.replace(scenario, **changes) if changes else scenario


def _compare_runs(scenario, duration, plant=None, controller=None, *, tail: int = 0):
    built_plant, built_controller = scenario.build()
    plant, controller = plant or built_plant, controller or built_controller
    kwargs = dict(
        initial_position=scenario.initial_position,
        duration=duration,
        control_period=scenario.control_period,
        self_motion=scenario.initial_self_motion,
    )
    reference = simulate(plant, controller, **kwargs)
    fast = simulate_compiled(plant, controller, **kwargs)
    assert (fast.status, fast.message) == (reference.status, reference.message)
    assert fast.time.shape == reference.time.shape
    good = np.arange(len(reference.time)) < len(reference.time) - tail
    fast, reference = _samples(fast, good), _samples(reference, good)
    # the internal coordinates are differences of the wrenches (a squeeze held at 0 N is
    # ~1e-6 N of ~100 N wrenches): their rounding is relative to the wrenches
    scales = {"internal": np.max(np.abs(reference.wrenches))}
    for field in (
        "pose",
        "pose_rate",
        "pose_desired",
        "pose_rate_desired",
        "theta",
        "theta_dot",
        "torque",
        "torque_rate",
        "wrenches",
        "internal",
        "internal_desired",
    ):
        assert (
            _relative(getattr(fast, field), getattr(reference, field), scales.get(field, 0.0)) <= RTOL_LOOP
        ), field
    ratio = fast.condition_number / reference.condition_number  # the documented bound
    n = plant.model.joint_count
    assert np.all(ratio >= 1 - RTOL) and np.all(ratio <= n * (1 + RTOL))
    return reference, fast


def _samples(result, keep):
    """``result`` with the samples ``keep`` (a boolean mask) only."""
    arrays = {
        f.name: getattr(result, f.name)[keep]
        for f in dataclasses.fields(result)
        if isinstance(getattr(result, f.name), np.ndarray) and getattr(result, f.name).shape[:1] == keep.shape
    }
    return dataclasses.replace(result, **arrays)


def _distinct_scenarios() -> list[str]:
    """The shipped scenarios, one of each run (sweep_line is paper_line with a [sweep])."""
    seen, names = [], []
    for name in SCENARIOS:
        run = dataclasses.replace(_scenario(name), name="")
        if run not in seen:
            seen.append(run)
            names.append(name)
    return names


@pytest.mark.parametrize("name", _distinct_scenarios())
def test_compiled_loop_matches_simulate_on_every_scenario(name):
    """Every shipped scenario: the paper's line for its whole second (the torque clip is
    exercised), the others for 0.3 s (the reference loop is Python: ~2 ms per sample for
    the six-joint chains)."""
    scenario = _scenario(name)
    reference, _ = _compare_runs(scenario, 1.0 if name == "paper_line" else 0.3)
    assert reference.success, reference.message
    if name == "paper_line":
        assert np.max(np.abs(reference.torque)) == 150.0


def test_mass_mismatch_and_two_substeps():
    """The plant heavier than the controller's model (the mass is a runtime input of the
    step) and 2 RK4 substeps (compiled in: a second library)."""
    scenario = _scenario("paper_line")
    plant = ReducedPlant(
        dataclasses.replace(
            scenario.mechanism, object=dataclasses.replace(scenario.mechanism.object, mass=15.0)
        ),
        torque_limit=150.0,
        substeps=2,
    )
    reference, _ = _compare_runs(scenario, 0.6, plant=plant)
    assert np.max(np.abs(reference.torque)) == 150.0
    assert reference.status == "out_of_tolerance"  # 11 mm > 5 mm: judged alike


def test_production_flags_give_the_same_run():
    """The paper's loop compiled with DEFAULT_FLAGS (-O2 -march=native: FMA contraction)
    against this file's build, which the other tests compare with simulate (rounding
    only, through a stable loop)."""
    scenario = _scenario("paper_line")
    plant, controller = scenario.build()
    loop = CompiledClosedLoop(plant, controller)
    production = build_library(
        [step_function(plant, controller)], flags=DEFAULT_FLAGS, scans=[Scan("rollout", "step")]
    )
    assert production.flags == DEFAULT_FLAGS == ("-O2", "-march=native")
    x0 = loop.initial_state(scenario.initial_position)
    references = loop.table(601)[0]
    p = loop.layout.parameters_of(10.0, 1e-3, samples=601, gains=loop.controller.gains)
    fast = loop.rollout(x0, references, p)
    other = production.fast["rollout"](x0, references, p)
    for a, b in zip(other, (fast.states[1:], fast.u, fast.cond, fast.observed)):
        assert _relative(np.asarray(a)[: len(b)].reshape(np.shape(b)), b) <= RTOL_LOOP


@pytest.mark.parametrize(
    "line",
    [
        Line((0.5, 1.2), (0.5, 2.3), 0.5),  # the desired point leaves the left arm's reach
        Line((-0.5, 0.5), (-1.1, 0.2), 0.5),  # the right arm is dragged through its stretched pose
    ],
    ids=["desired-unreachable", "plant-non-finite"],
)
def test_five_bar_failure_is_reported_like_the_reference(line):
    """A failing run stops at the same sample with the same status and message; the
    arrays agree up to the last samples before the failure (where the plant heads through
    a stretched pose and its state, and every rounding difference with it, grows ~10x per
    control period: measured 1e-14 five samples before, 1e-9 at the last one)."""
    scenario = _scenario("paper_line", trajectory=line, initial_position=line.start)
    reference, _ = _compare_runs(scenario, 0.5, tail=FAILURE_TAIL)
    assert not reference.success


def test_box_failure_is_reported_like_the_reference():
    """The box pulled out of the arms' reach mid-run: the same failing sample and message
    (arrays as in the five-bar's failures)."""
    scenario = _scenario("dual_arm_box", trajectory=Line((0.0, 0.6), (0.0, 1.4), 0.5))
    reference, _ = _compare_runs(scenario, 0.4, tail=FAILURE_TAIL)
    assert not reference.success and 0.1 < reference.time[-1] < 0.4


@pytest.mark.parametrize("name", ["five_bar", "dual_arm_box"])
def test_limit_failure_is_sample_failure_on_every_sample(name):
    """The run limits over all samples at once against RunLimits.sample_failure sample by
    sample (the reference's definition): the same first sample and failure, for random
    angles (elbows flipping at random on the five-bar's chart arm) and errors crossing
    their divergence thresholds after their windows."""
    mechanism, s0, _ = controller_of("case", name)
    chart, limits = Chart(mechanism), RunLimits()
    rng = np.random.default_rng(6)
    for trial in range(20):
        n = 40
        theta = []
        for _ in range(n):
            q, _ = chart.configuration(s0 + rng.normal(scale=0.02, size=chart.size))
            theta.append(q)
        theta = np.array(theta)
        if name == "five_bar" and trial % 2:  # the left elbow flips at a random sample
            theta[rng.integers(n) :, 1] *= -1.0
        time = np.arange(n) * 0.05
        tracking = rng.uniform(0, 0.15, n) * (rng.uniform(size=n) < 0.2)
        force = rng.uniform(0, 1500.0, n) * (rng.uniform(size=n) < 0.2)
        k, failure = limit_failure(mechanism, limits, time, theta, tracking, force)
        expected = next(
            (
                (j, f)
                for j in range(n)
                if (f := limits.sample_failure(mechanism, time[j], theta[j], 0.0, tracking[j], force[j]))
                is not None
            ),
            (n, None),
        )
        assert (k, failure) == expected, trial


def test_unreachable_start_raises_like_the_reference():
    scenario = _scenario("dual_arm_box")
    plant, controller = scenario.build()
    loop = CompiledClosedLoop(plant, controller)
    with pytest.raises(UnreachableError) as expected:
        simulate(plant, controller, initial_position=(3.0, 0.5, 0.0), duration=0.1)
    with pytest.raises(UnreachableError) as raised:
        loop.simulate(initial_position=(3.0, 0.5, 0.0), duration=0.1)
    assert str(raised.value) == str(expected.value)
    p = loop.layout.parameters_of(2.0, 1e-3, gains=controller.gains, inertia=0.03)
    assert math.isclose(p[0, 1], 1e-3) and p[0, loop.layout.inertia] == 0.03
