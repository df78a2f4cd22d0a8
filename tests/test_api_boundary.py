"""The Python API checks its arguments at the boundary, the command line refuses flags it
would ignore, and no run can grow without bound (issue 13, "The Python API checks at the
boundary", "No runaway runs", "Flags that are silently ignored")."""

from __future__ import annotations

import os
import re
from importlib import resources

import numpy as np
import pytest

import closedchain as cc
import closedchain.analysis.sweep as sweep_module
import closedchain.analysis.comparison as comparison_module
import closedchain.analysis.reproduction as reproduction_module
import closedchain.analysis.scenario as scenario_module
import closedchain.simulation.reduced_plant as plant_module
from closedchain.analysis.sweep import load_sweep
from closedchain.errors import ConfigError, MissingDependencyError, ParameterError, ShapeError
from closedchain.interfaces.cli import main
from closedchain.simulation.plants import make_plant

SCENARIOS = resources.files("closedchain") / "scenarios"
PAPER_LINE = (SCENARIOS / "paper_line.toml").read_text()
LINE = cc.Line(start=(0.1, 0.1), end=(0.9, 0.1), duration=1.0)
START = (0.05, 0.05)


def _controller(model=None, **options):
    return cc.TrajectoryForceController(model or cc.FiveBar(), LINE, **options)


def _simulate(plant=None, controller=None, **options):
    return cc.simulate(
        plant or cc.ReducedPlant(cc.FiveBar()),
        controller or _controller(),
        initial_position=START,
        **{"duration": 0.02, **options},
    )


# ------------------------------------------------------------------ numbers agree
def test_numpy_scalars_are_numbers_everywhere():
    """Today ReducedPlant(torque_limit=np.float32(150)) was refused ("expected a positive
    number") while FiveBar, OuterLoop and the trajectories accepted numpy scalars."""
    model = cc.FiveBar(object_mass=np.float32(10.0), base_separation=np.int64(1))
    plant = cc.ReducedPlant(model, torque_limit=np.float32(150), substeps=np.int64(4))
    assert plant.torque_limit == 150.0 and type(plant.torque_limit) is float
    assert plant.substeps == 4 and type(plant.substeps) is int
    loop = cc.OuterLoop(position_poles=np.array([-10.0, -20.0, -30.0]), force_gain=np.float32(300))
    controller = _controller(model, outer_loop=loop, cond_limit=np.float64(1e6))
    result = _simulate(
        plant,
        controller,
        duration=np.float64(0.02),
        control_period=np.float64(1e-3),
        input_delay=np.float32(0.0),
    )
    assert result.success
    for kind in ("mujoco", "pinocchio"):
        try:
            engine = make_plant(kind, model, torque_limit=np.float32(150))
        except MissingDependencyError:
            continue
        assert engine.torque_limit == 150.0


@pytest.mark.parametrize(
    "build, words",
    [
        (lambda: cc.ReducedPlant(cc.FiveBar(), torque_limit=True), "torque_limit = True"),
        (lambda: cc.ReducedPlant(cc.FiveBar(), torque_limit="150"), "torque_limit = '150'"),
        (lambda: cc.ReducedPlant(cc.FiveBar(), substeps=4.0), "rk4_substeps = 4.0"),
        (lambda: cc.OuterLoop(force_gain=np.bool_(True)), "force_gain"),
        (lambda: cc.OuterLoop(force_gain="300"), "force_gain = '300'"),
        (lambda: cc.OuterLoop(position_poles=("-10", "-20", "-30")), "position_poles"),
        (lambda: _controller(cond_limit="1e6"), "cond_limit = '1e6'"),
        (lambda: _simulate(input_delay="0"), "input_delay = '0'"),
    ],
    ids=[
        "bool limit",
        "string limit",
        "float substeps",
        "numpy bool gain",
        "string gain",
        "string poles",
        "string cond_limit",
        "string delay",
    ],
)
def test_bools_and_strings_are_not_numbers(build, words):
    with pytest.raises(ParameterError, match="expected") as error:
        build()
    assert words in str(error.value)


def test_vectors_of_strings_or_bools_are_shape_errors_that_name_the_argument():
    for value in (("a", "b"), (True, False), (None, 1.0)):
        with pytest.raises(ShapeError, match=r"force_setpoint = .*: expected 2 real numbers"):
            cc.ConstantForce(value)


# ------------------------------------------------------------------ wrong objects
@pytest.mark.parametrize(
    "build, words",
    [
        (lambda: cc.ReducedPlant("x"), "model = 'x': expected a Mechanism or a FiveBar"),
        (
            lambda: cc.TrajectoryForceController(cc.FiveBar(), None),
            "trajectory = None: expected a trajectory",
        ),
        (lambda: cc.TrajectoryForceController("x", LINE), "model = 'x': expected a Mechanism or a FiveBar"),
        (
            lambda: _controller(force_setpoint=(1.0, 1.5)),
            "force_setpoint = (1.0, 1.5): expected a callable of t, e.g. ConstantForce((1.0, 1.5))",
        ),
        (lambda: _controller(outer_loop={}), "outer_loop = {}: expected an OuterLoop"),
        (
            lambda: cc.simulate(
                _controller(), cc.ReducedPlant(cc.FiveBar()), initial_position=START, duration=0.02
            ),
            "plant = a TrajectoryForceController, controller = a ReducedPlant: swapped",
        ),
        (lambda: _simulate(plant=cc.FiveBar()), "plant = a FiveBar: expected a Plant"),
        (lambda: _simulate(controller=LINE), "controller = a Line: expected a Controller"),
    ],
    ids=[
        "plant model",
        "no trajectory",
        "controller model",
        "set-point tuple",
        "outer loop dict",
        "swapped",
        "not a plant",
        "not a controller",
    ],
)
def test_wrong_objects_are_refused_where_they_are_given(build, words):
    """Today each was accepted and failed later inside simulate with an AttributeError or
    a TypeError."""
    with pytest.raises(ParameterError) as error:
        build()
    assert words in str(error.value)
    assert "\n" not in str(error.value)


def test_engines_check_their_model_too():
    try:
        make_plant("mujoco", cc.FiveBar())
    except MissingDependencyError:
        pytest.skip("MuJoCo is not installed")
    from closedchain.simulation.mujoco_plant import MujocoPlant

    with pytest.raises(ParameterError, match="model = 'x': expected a Mechanism or a FiveBar"):
        MujocoPlant("x")


# ------------------------------------------------------------------ run settings
def test_duration_must_be_a_whole_number_of_periods_as_on_the_command_line():
    """Today simulate(duration=0.0505) at 1 ms ran 0.05 s without a word."""
    with pytest.raises(
        ParameterError,
        match=r"duration = 0.0505: expected a whole number of "
        r"control periods \(0.001 s\), e.g. 0.05 s",
    ):
        _simulate(duration=0.0505)


def test_an_input_delay_as_long_as_the_run_is_refused():
    """Today it returned success although no command ever reached the plant."""
    with pytest.raises(
        ParameterError,
        match=r"input_delay = 0.02 s: expected less than the "
        r"duration 0.02 s",
    ):
        _simulate(input_delay=0.02)
    assert _simulate(input_delay=0.01).success


@pytest.mark.parametrize("mass", [1e11, 1e-12])
def test_an_absurd_mass_is_named_not_blamed_on_geometry(mass, tmp_path, capsys):
    """Today: "a singular configuration ... (an arm is stretched or folded)", no word of the
    mass. The start is fine with a mass near the links' scale (14 kg at 1 m links)."""
    with pytest.raises(cc.SingularConfigurationError) as error:
        _simulate(cc.ReducedPlant(cc.FiveBar(object_mass=mass)), _controller(cc.FiveBar(object_mass=mass)))
    assert f"object_mass = {mass:g} kg makes Phi = [A; D] ill-conditioned" in str(error.value)
    with pytest.raises(
        cc.SingularConfigurationError, match=re.escape(f"the controller's object_mass = {mass:g} kg makes")
    ):
        q, pose = cc.model.Chart(cc.FiveBar().mechanism()).configuration(np.r_[2.32, -3.07])
        _controller(cc.FiveBar(object_mass=mass)).evaluate(0.0, np.r_[q, np.zeros(8)])
    for text, name in (
        (f"object_mass = {mass!r}\n", "object_mass"),
        ("object_mass = 10.0\n", "nominal_mass"),
    ):
        scenario = PAPER_LINE.replace("object_mass = 10.0\n", text).replace(
            "nominal_mass = 10.0", f"nominal_mass = {mass!r}"
        )
        path = tmp_path / "mass.toml"
        path.write_text(scenario)
        assert main(["simulate", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
        err = capsys.readouterr().err.strip()
        assert "initial_position (0.05, 0.05) m: cond(Phi) = " in err, err
        assert f"{name} = {mass:g} kg makes Phi = [A; D] ill-conditioned" in err, err
        assert "stretched or folded" not in err and len(err.splitlines()) == 1


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # Gamma2 is singular there
def test_a_stretched_arm_is_still_blamed_on_geometry():
    with pytest.raises(cc.SingularConfigurationError, match="is singular") as error:
        cc.FiveBar().equilibrium_torques([0.5, 0.0], [1.0, 1.5])
    assert "object_mass" not in str(error.value)


# ------------------------------------------------------------------ runaway runs
def test_a_run_longer_than_the_sample_bound_is_refused_up_front(tmp_path, capsys, monkeypatch):
    """Today 1e6 s was accepted, and its path check grew memory by ~100 MB/s."""
    monkeypatch.setattr(scenario_module, "run_scenario", lambda *a, **k: pytest.fail("ran"))
    path = tmp_path / "long.toml"
    path.write_text(PAPER_LINE.replace("duration = 1.0\ncontrol", "duration = 1e6\ncontrol"))
    assert main(["simulate", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        "[simulation] duration = 1000000.0: 1e+09 control samples at 0.001 s; expected at most 1e+06" in err
        and len(err.splitlines()) == 1
    )
    with pytest.raises(ParameterError, match="duration = 1000000.0: 1e"):
        _simulate(duration=1e6)
    sweep = (
        (SCENARIOS / "sweep_line.toml")
        .read_text()
        .replace("control_period = {choice = [0.001, 0.002]}", "control_period = {choice = [1e-9, 0.002]}")
    )
    path.write_text(sweep)
    with pytest.raises(ConfigError, match=r"\[sweep\] control_period = 1e-09: 1e\+09 samples"):
        load_sweep(path)


@pytest.mark.parametrize(
    "command, option, target",
    [
        (["reproduce"], "--jobs", "run_reproduction"),
        (["compare", "--quick"], "--jobs", "run_comparison"),
        (["sweep", str(SCENARIOS / "sweep_line.toml"), "--n", "2"], "--workers", "run_sweep"),
    ],
)
def test_jobs_beyond_the_cores_are_capped_with_a_note(tmp_path, capsys, monkeypatch, command, option, target):
    """Today --jobs 100000 started 100 000 processes."""
    seen = {}

    def work(*args, **kwargs):
        seen["workers"] = kwargs["workers"]
        raise ConfigError("stop here")

    # the CLI imports its work functions when a command runs: patch them where they live
    module = {
        "run_sweep": sweep_module,
        "run_reproduction": reproduction_module,
        "run_comparison": comparison_module,
    }[target]
    monkeypatch.setattr(module, target, work)
    assert main([*command, "--out", str(tmp_path / "out"), option, "100000", "--quiet"]) == 2
    cores = os.cpu_count() or 1
    assert seen["workers"] == cores
    assert (
        f"note: {option} 100000 is more than the {cores} CPU cores; using {cores}" in capsys.readouterr().err
    )


def test_solve_ivp_gives_up_instead_of_hanging(monkeypatch):
    """Today solve_ivp ran for more than 5 minutes at a mid-run singularity (where RK4 fails
    at 0.313 s). Its evaluations per control period are bounded; here the bound is lowered
    so that a smooth period exceeds it."""
    monkeypatch.setattr(plant_module, "IVP_MAX_EVALUATIONS", 5)
    result = _simulate(cc.ReducedPlant(cc.FiveBar(), method="solve_ivp", backend="numpy"))
    assert result.status == "failed" and len(result.time) == 1
    assert result.message == (
        "t = 0.001 s: solve_ivp took more than 5 evaluations in one "
        "control period (its step size collapsed: an arm is at or near "
        "a stretched or folded pose)"
    )


def test_ctrl_c_inside_simulate_returns_the_samples_so_far():
    """KeyboardInterrupt (or the SystemError a compiled CasADi call turns it into) ends the
    run with status "interrupted"; the samples before it are kept."""
    for error in (KeyboardInterrupt(), SystemError("returned a result with an exception set")):

        def progress(done, total, error=error):
            if done == 5:
                if isinstance(error, SystemError):
                    try:
                        raise KeyboardInterrupt
                    except KeyboardInterrupt as interrupt:
                        raise error from interrupt
                raise error

        result = _simulate(progress=progress)
        assert result.status == "interrupted" and not result.success
        assert result.message == "interrupted (Ctrl-C) at t = 0.004 s"
        assert len(result.time) == len(result.theta) == len(result.condition_number) == 5
    with pytest.raises(SystemError):  # a SystemError of its own is not swallowed
        _simulate(progress=lambda done, total: (_ for _ in ()).throw(SystemError("bug")))


# ------------------------------------------------------------------ ignored flags
def test_flags_that_would_be_ignored_are_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(scenario_module, "run_scenario", lambda *a, **k: pytest.fail("ran"))
    line = tmp_path / "line.toml"
    line.write_text(PAPER_LINE)
    out = str(tmp_path / "out")
    assert main(["simulate", str(line), "--out", out, "--link-mass", "0.1"]) == 2
    assert "--link-mass 0.1: applies to --plant mujoco or pinocchio" in capsys.readouterr().err
    ivp = tmp_path / "ivp.toml"
    ivp.write_text(PAPER_LINE.replace("rk4_substeps = 4", 'rk4_substeps = 4\nintegrator = "solve_ivp"'))
    for plant in ("mujoco", "pinocchio"):
        assert main(["simulate", str(ivp), "--out", out, "--plant", plant]) == 2
        err = capsys.readouterr().err
        assert (
            f"[simulation] integrator = 'solve_ivp': only --plant reduced offers it; "
            f"--plant {plant} integrates with its own RK4" in err
        )
        with pytest.raises(ParameterError, match="integrator = 'solve_ivp': only the reduced"):
            make_plant(plant, cc.FiveBar(), method="solve_ivp")
    for speed in ("inf", "nan", "0", "-1"):
        assert main(["animate", str(tmp_path), "--out", str(tmp_path / "x.gif"), "--speed", speed]) == 2
        assert f"--speed {float(speed)}: expected a positive finite number" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.gif").exists()


def test_casadi_numpy_mode_is_explicit():
    """Issue 12: CasADi >= 3.7.2 warns (FutureWarning) at a numpy function on a CasADi
    value unless a numpy mode is chosen. Importing a numerical layer (closedchain.model,
    which every other numerical layer imports) chooses it (legacy, -1) when the user has
    not, so np.sin of a DM is silent even with FutureWarning as an
    error; a fresh interpreter where the user chose mode 1 first keeps it."""
    import subprocess
    import sys
    import warnings

    import casadi as ca

    import closedchain.model  # noqa: F401

    if not hasattr(ca.GlobalOptions, "getNumpyMode"):
        pytest.skip("CasADi before 3.7.2 has one numpy behaviour and no warning")
    assert ca.GlobalOptions.getNumpyMode() != 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)
        assert np.asarray(np.sin(ca.DM(0.5))).item() == pytest.approx(np.sin(0.5), rel=1e-15)
    code = (
        "import casadi as ca; ca.GlobalOptions.setNumpyMode(1); import closedchain.model; "
        "print(ca.GlobalOptions.getNumpyMode())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    assert out.strip() == "1"
