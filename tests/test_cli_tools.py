"""simulate's outputs, animate, and the message for a missing optional engine."""

from __future__ import annotations

import builtins
import json
from importlib import resources

import numpy as np
import pytest
from PIL import Image

from closedchain.errors import MissingDependencyError
from closedchain.interfaces.cli import main
from closedchain.model import FiveBar
from closedchain.simulation import RunLayout, timeseries_columns
from closedchain.simulation.plants import make_plant

PAPER_CIRCLE = resources.files("closedchain") / "scenarios" / "paper_circle.toml"


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """The paper's circle, shortened to 0.3 s, simulated on the reduced plant."""
    folder = tmp_path_factory.mktemp("run")
    config = folder / "short.toml"
    config.write_text(PAPER_CIRCLE.read_text().replace("duration = 2.0", "duration = 0.3"))
    out = folder / "out"
    assert main(["simulate", str(config), "--out", str(out), "--quiet"]) == 0
    return out


#: The paper's five-bar columns, as the README documents them (and as they were before the
#: general model: the generalization must not rename them).
PAPER_COLUMNS = (
    "t,x,y,x_d,y_d,vx,vy,vx_d,vy_d,theta1,theta2,theta3,theta4,tau1,tau2,tau3,tau4,"
    "F1x,F1y,F2x,F2y,FIx,FIy,FIx_d,FIy_d"
).split(",")


def test_simulate_writes_the_documented_files(short_run):
    mechanism = FiveBar().mechanism()
    assert timeseries_columns(RunLayout.of(mechanism, ("FIx", "FIy"))) == PAPER_COLUMNS
    with open(short_run / "timeseries.csv") as handle:
        assert handle.readline().strip() == ",".join(PAPER_COLUMNS)  # no closure column
    table = np.loadtxt(short_run / "timeseries.csv", delimiter=",", skiprows=1)
    assert table.shape == (301, 25)
    np.testing.assert_allclose(table[:, 0], np.arange(301) * 1e-3, atol=1e-12)
    # The recorded interaction force is F1 - F2 of the recorded arm forces.
    np.testing.assert_allclose(table[:, 21:23], table[:, 17:19] - table[:, 19:21], atol=1e-8)
    metrics = json.loads((short_run / "metrics.json").read_text())
    assert metrics["status"] == "success" and metrics["plant"] == "reduced"
    assert [arm["elbow"] for arm in metrics["scenario"]["arm"]] == [-1, 1]
    assert (short_run / "overview.png").stat().st_size > 10_000


def test_timeseries_columns_hold_what_their_names_say(short_run):
    """Each named column of timeseries.csv against an independent formula (not the
    result object that wrote it); the file is written with %.10g, so ~1e-9:
    * x, y: the left arm's tip l1 (cos t1, sin t1) + l2 (cos(t1+t2), sin(t1+t2)), and
      the right arm's from its base (1, 0) with theta3, theta4 (the closure);
    * x_d, y_d, vx_d, vy_d: the circle c + r (cos wt, sin wt), w = 2 pi / 2 s;
    * vx, vy: central differences of x, y (truncation h^2 |p^(3)| / 6 and the 1e-10
      rounding of x over 2h: well under 0.2 % of the peak speed);
    * FIx_d, FIy_d: the file's set-point (1.0, 1.5) N; |tau| <= the 150 N m limit."""
    import csv

    with open(short_run / "timeseries.csv") as handle:
        rows = list(csv.DictReader(handle))
    c = {name: np.array([float(row[name]) for row in rows]) for name in rows[0]}
    t1, t2, t3, t4 = c["theta1"], c["theta2"], c["theta3"], c["theta4"]
    left = np.stack([np.cos(t1) + np.cos(t1 + t2), np.sin(t1) + np.sin(t1 + t2)], axis=1)
    right = np.stack([1.0 + np.cos(t3) + np.cos(t3 + t4), np.sin(t3) + np.sin(t3 + t4)], axis=1)
    xy = np.stack([c["x"], c["y"]], axis=1)
    np.testing.assert_allclose(xy, left, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(xy, right, rtol=1e-9, atol=1e-8)
    w = 2.0 * np.pi / 2.0
    t = c["t"]
    np.testing.assert_allclose(c["x_d"], 0.5 + 0.25 * np.cos(w * t), atol=1e-9)
    np.testing.assert_allclose(c["y_d"], 1.55 + 0.25 * np.sin(w * t), atol=1e-9)
    np.testing.assert_allclose(c["vx_d"], -0.25 * w * np.sin(w * t), atol=1e-9)
    np.testing.assert_allclose(c["vy_d"], 0.25 * w * np.cos(w * t), atol=1e-9)
    h = t[1] - t[0]
    for name, position in (("vx", c["x"]), ("vy", c["y"])):
        central = (position[2:] - position[:-2]) / (2 * h)
        np.testing.assert_allclose(c[name][1:-1], central, atol=2e-3 * np.abs(central).max())
    np.testing.assert_array_equal(c["FIx_d"], 1.0)
    np.testing.assert_array_equal(c["FIy_d"], 1.5)
    assert max(np.abs(c[f"tau{i}"]).max() for i in range(1, 5)) <= 150.0


def test_animate_draws_a_gif(short_run, tmp_path, capsys):
    gif = tmp_path / "run.gif"
    assert main(["animate", str(short_run), "--out", str(gif), "--fps", "10", "--speed", "0.5"]) == 0
    with Image.open(gif) as image:
        assert image.n_frames == 7  # 0.3 s at 0.05 s of simulated time per frame
        assert image.size[0] > 300
    assert main(["animate", str(tmp_path), "--out", str(tmp_path / "x.gif")]) == 2
    assert "no timeseries.csv" in capsys.readouterr().err
    assert main(["animate", str(short_run), "--out", str(tmp_path / "x.mp4")]) == 2
    assert "ending in .gif" in capsys.readouterr().err
    # 0.3 s at --speed 1e-6 would be 3e6 frames: refused, not drawn until memory runs out
    assert main(["animate", str(short_run), "--out", str(tmp_path / "x.gif"), "--speed", "1e-6"]) == 2
    assert "expected at most 5000" in capsys.readouterr().err
    assert main(["animate", str(short_run), "--out", str(tmp_path / "x.gif"), "--fps", "100000"]) == 2
    assert "1 to 100 frames per second" in capsys.readouterr().err
    broken = tmp_path / "broken"
    broken.mkdir()
    lines = (short_run / "timeseries.csv").read_text().splitlines()
    (broken / "timeseries.csv").write_text("\n".join([lines[0], lines[2], lines[1], *lines[3:]]))
    assert main(["animate", str(broken), "--out", str(tmp_path / "x.gif")]) == 2
    assert "column t must increase" in capsys.readouterr().err
    (broken / "timeseries.csv").write_bytes(b"t,x\n\xff\xfe")
    assert main(["animate", str(broken), "--out", str(tmp_path / "x.gif")]) == 2
    assert "not UTF-8" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()


def test_missing_engine_says_how_to_install(monkeypatch):
    real_import = builtins.__import__

    def no_engines(name, *args, **kwargs):
        if name in ("mujoco", "pinocchio"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_engines)
    for kind, package in (("mujoco", "MuJoCo"), ("pinocchio", "Pinocchio")):
        with pytest.raises(
            MissingDependencyError, match=rf"{package} is not installed: pip install 'closedchain\[{kind}\]'"
        ):
            make_plant(kind, FiveBar())


def test_bad_plant_options(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", str(PAPER_CIRCLE), "--out", str(out), "--link-mass", "-1"]) == 2
    assert "--link-mass -1" in capsys.readouterr().err
    assert main(["reproduce", "--out", str(out), "--jobs", "0"]) == 2
    assert "--jobs 0" in capsys.readouterr().err
    assert not out.exists()


def test_a_run_failing_midway_writes_what_it_has_and_exits_1(tmp_path, capsys):
    """k_F h = 10 > 2: the force loop of the sampled controller diverges (the stability
    limit the comparison measured); the run ends at a singular configuration. Exit 1, one
    line on stderr, timeseries.csv up to the failure, the failure in metrics.json."""
    config = tmp_path / "unstable.toml"
    config.write_text(PAPER_CIRCLE.read_text().replace("force_gain = 300.0", "force_gain = 10000.0"))
    out = tmp_path / "out"
    assert main(["simulate", str(config), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "written to" in err[0]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed" and metrics["message"] in err[0]
    table = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1, ndmin=2)
    assert 1 <= len(table) < 2001 and np.all(np.isfinite(table))


def test_simulate_on_mujoco_from_the_command_line(tmp_path):
    pytest.importorskip("mujoco")
    config = tmp_path / "short.toml"
    config.write_text(PAPER_CIRCLE.read_text().replace("duration = 2.0", "duration = 0.05"))
    out = tmp_path / "out"
    assert main(["simulate", str(config), "--plant", "mujoco", "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["plant"] == "mujoco" and metrics["status"] == "success"
    with open(out / "timeseries.csv") as handle:
        header = handle.readline().strip().split(",")
    assert header == [*PAPER_COLUMNS, "closure_error"]
    table = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert table.shape == (51, len(header)) and table[:, -1].max() < 1e-5  # closed: < 10 um


def test_help_imports_no_numerical_code():
    """Issue 12: ``closedchain --help`` took a second because the CLI imported numpy,
    CasADi and matplotlib eagerly. The package loads lazily (PEP 562) and the commands
    import their layers when they run; a fresh interpreter that parses ``--help`` has
    imported none of them (a module check, not a timing)."""
    import subprocess
    import sys

    code = (
        "import sys\nfrom closedchain.interfaces.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('numpy', 'casadi', 'matplotlib', 'scipy', 'tqdm') "
        "if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_the_lazy_package_exports_every_public_name():
    """``from closedchain import X`` for every name of ``__all__`` gives the object of the
    layer that defines it (the lazy table and ``__all__`` cannot drift apart)."""
    import importlib

    import closedchain

    for name in closedchain.__all__:
        value = getattr(closedchain, name)
        module = importlib.import_module(value.__module__)
        assert value is getattr(module, name) or value is getattr(module, value.__name__)
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        closedchain.Nope  # noqa: B018


def test_the_run_bar_shows_the_real_total_from_its_first_frame(capsys):
    """Issue 12: the progress bar first showed ``0/1`` and then ``0/39``. The bar is drawn
    at the first report, with that report's total."""
    from closedchain.interfaces.progress import run_bar

    with run_bar("reproduce", False) as progress:
        progress("line", 0, 39)
        progress("line", 1, 39)
    err = capsys.readouterr().err
    assert "0/39" in err and "1/39" in err and "/1 " not in err and "0/1|" not in err
