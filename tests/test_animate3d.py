"""Seeing a 3-D run (issue 10, "Seeing it"): the per-link frames, the GIF, the viewer.

* The frames drawn come from the model's kinematics (:func:`closedchain.model.urdf.
  link_frames`): the last is the tip pose, and every one is Pinocchio's
  ``framesForwardKinematics`` frame of the same joint (1e-12: a chain of ~8 rigid-motion
  products of unit-size numbers rounds at ~1e-15).
* The GIF of a short closed-loop run of two UR5s (tests/test_control3d.py's mechanism and
  controller, 0.06 s): the stated number of frames, drawn content in the scene and in the
  panels, frames that change; the arrows start at the grasp points, which are the arms'
  tips (the closure holds to 1e-8 m in the run), and their length is the force times the
  scale the legend states; a failed run's title says so; bad input is one line and writes
  nothing.
* The viewer's data (:func:`viewer_items`) without viser; viser itself only if installed.
"""

from __future__ import annotations

import math
import re
import socket
import sys
import urllib.request

import numpy as np
import pytest
from PIL import Image

import _closed3d_states as cs
from closedchain.errors import MissingDependencyError, ParameterError, ShapeError
from closedchain.interfaces import viewer3d
from closedchain.interfaces._draw3d import equivalent_box, scene_3d
from closedchain.interfaces.animate3d import animate_3d, frame_figure_3d
from closedchain.model import urdf as u
from closedchain.model.mechanism3d import RigidBody
from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d

MECH = cs.pair("ur5", "ur5")
FAILED = "FAILED at t = 0.06 s (closure)"
CLOSURE = 1e-8  # m: bound on the run's closure error (measured 2.2e-9 at h = 2 ms)


@pytest.fixture(scope="module")
def run():
    """0.06 s of the closed loop at 2 ms (31 samples), test_control3d's set-up."""
    import test_control3d as tc
    from closedchain.control.controller3d import TrajectoryForceController3D
    from closedchain.control.reference import ConstantForce
    from closedchain.model.statics3d import static_torques_3d

    controller = TrajectoryForceController3D(
        tc.MECH, tc.TRAJECTORY, force_setpoint=ConstantForce(tuple(tc.SETPOINT))
    )
    tau0 = static_torques_3d(tc.MECH, tc.Q0, tc.SETPOINT + tc.DELTA)
    result = simulate_3d(
        ReducedPlant3D(tc.MECH, substeps=1),
        controller,
        q0=tc.Q0,
        tau0=tau0,
        duration=0.06,
        control_period=2e-3,
    )
    assert result.closure_error.max() < CLOSURE
    return result


# ------------------------------------------------------------------ the link frames
def test_link_frames_end_at_the_tip_and_are_pinocchios_frames():
    pin = pytest.importorskip("pinocchio")
    from test_urdf import pinocchio_model

    rng = np.random.default_rng(4)
    for arm in (cs.arm("ur5", "right"), u.panda_arm(base_position=(0.1, 0.2, 0.3), name="p")):
        model = pinocchio_model(arm)
        data = model.createData()
        low, high = np.maximum(arm.limits.lower, -2.5), np.minimum(arm.limits.upper, 2.5)
        for q in rng.uniform(low, high, (3, arm.n_joints)):
            frames = u.link_frames(arm, q)
            assert frames.positions.shape == (arm.n_joints + 2, 3)
            tip = u.tip_pose(arm, q)
            assert np.abs(frames.positions[-1] - tip.position).max() < 1e-12
            assert np.abs(frames.rotations[-1] - tip.rotation).max() < 1e-12
            pin.framesForwardKinematics(model, data, q)
            base = pin.XYZQUATToSE3(np.array([*arm.base_position, *arm.base_orientation]))
            expected = (
                [base]
                + [data.oMf[model.getFrameId(name, pin.FrameType.JOINT)] for name in arm.joint_names]
                + [data.oMf[model.getFrameId(arm.tip_link)]]
            )
            for i, placement in enumerate(expected):
                assert np.abs(frames.positions[i] - placement.translation).max() < 1e-12, i
                assert np.abs(frames.rotations[i] - placement.rotation).max() < 1e-12, i
            jacobian = pin.computeJointJacobians(model, data, q)  # WORLD: (v; w) columns
            np.testing.assert_allclose(frames.axes, jacobian[3:].T, rtol=0, atol=1e-12)


def test_equivalent_box_inverts_the_box_inertia():
    """RigidBody.box's inertia gives back its edges; a turned inertia turns the box."""
    body = RigidBody.box(2.0, (0.1, 0.3, 0.2))
    size, axes, centre, _ = equivalent_box(_with_object(body))
    np.testing.assert_allclose(size, (0.1, 0.3, 0.2), rtol=1e-12)
    np.testing.assert_array_equal(axes, np.eye(3))
    np.testing.assert_array_equal(centre, body.com)
    turn = u.quaternion_matrix(np.array([0.1, 0.3, -0.2, 0.9]) / np.linalg.norm([0.1, 0.3, -0.2, 0.9]))
    turned = RigidBody(2.0, turn @ np.array(body.inertia) @ turn.T)
    size, axes, _, _ = equivalent_box(_with_object(turned))
    np.testing.assert_allclose(np.sort(size), (0.1, 0.2, 0.3), rtol=1e-9)
    for edge, column in zip(size, axes.T):  # each edge lies along a turned object axis
        source = {0.1: 0, 0.3: 1, 0.2: 2}[round(float(edge), 6)]
        assert abs(abs(column @ turn[:, source]) - 1.0) < 1e-9
    assert abs(np.linalg.det(axes) - 1.0) < 1e-12


def _with_object(body):
    from closedchain.model.mechanism3d import Mechanism3D

    return Mechanism3D(MECH.arms, body, MECH.grasps)


# ------------------------------------------------------------------ the GIF
def _pixels_near(image: np.ndarray, colour, distance=40.0) -> int:
    return int((np.linalg.norm(image - np.array(colour, float), axis=-1) < distance).sum())


def test_gif_has_the_stated_frames_and_draws_scene_and_panels(run, tmp_path):
    out = tmp_path / "run.gif"
    fps, speed = 20, 0.2
    count = animate_3d(run, MECH, out, fps=fps, speed=speed)
    expected = math.floor((run.time[-1] - run.time[0]) * fps / speed + 1e-9) + 1
    assert count == expected == 7
    gif = Image.open(out)
    assert gif.n_frames == count and gif.size == (1000, 560)
    pictures = []
    for index in (0, count - 1):
        gif.seek(index)
        pictures.append(np.asarray(gif.convert("RGB"), dtype=float))
    width = pictures[0].shape[1]
    for picture in pictures:
        scene, panels = picture[:, : int(0.6 * width)], picture[:, int(0.66 * width) :]
        for colour in ((31, 119, 180), (44, 160, 44)):  # each arm in the scene
            assert _pixels_near(scene, colour) > 300
        assert _pixels_near(panels, (31, 119, 180)) > 100  # the tension curve
        assert _pixels_near(panels, (214, 39, 40)) > 100  # the tracking error
        assert (np.abs(panels - 255).sum(axis=-1) > 30).mean() > 0.05
    moved = np.abs(pictures[0] - pictures[1]).sum(axis=-1) > 30
    assert moved[:, : int(0.6 * width)].sum() > 100  # the scene moves
    assert moved[:, int(0.66 * width) :].sum() > 50  # the cursor moves


def _title(figure) -> str:
    return next(t for t in figure.texts if t.get_text().startswith("t = "))


def test_failed_run_is_marked_in_the_title(run):
    done = frame_figure_3d(run, MECH)
    failed = frame_figure_3d(run, MECH, status=FAILED)
    assert _title(done).get_text() == "t = 0.060 s of 0.060 s   completed"
    text = _title(failed).get_text()
    assert FAILED in text and text.endswith("<- the run fails here")
    assert _title(failed).get_color() == "crimson" != _title(done).get_color()
    early = frame_figure_3d(run, MECH, time=0.02, status=FAILED)
    assert "fails here" not in _title(early).get_text()  # only at the last sample


def test_arrow_scale_is_stated_and_arrows_start_at_the_tips(run):
    figure = frame_figure_3d(run, MECH, time=0.03)
    title = figure.legends[0].get_title().get_text()
    match = re.fullmatch(r"arrows \(from the grasp point\): (\S+) N per (\S+) m", title)
    assert match, title
    newtons, metres = float(match[1]), float(match[2])
    for number in (newtons, metres):  # a 1-2-5 round number
        assert round(number / 10 ** math.floor(math.log10(number)), 9) in (1.0, 2.0, 5.0)
    k = int(np.searchsorted(run.time, 0.03 - 1e-12))
    ax = figure.axes[0]
    shafts = [
        np.asarray(c._segments3d[0]) for c in ax.collections if len(getattr(c, "_segments3d", ())) == 3
    ]  # shaft + 2 head strokes
    assert len(shafts) == 2
    assert not any(t.get_text() for t in ax.texts)  # nothing was shortened
    start = 0
    for shaft, arm, part in zip(shafts, MECH.arms, MECH.constraint_slices()):
        q = run.theta[k, start : start + arm.n_joints]
        start += arm.n_joints
        tip = u.link_frames(arm, q).positions[-1]
        tail, head = sorted(shaft, key=lambda end: np.linalg.norm(end - tip))  # either order
        assert np.abs(tail - tip).max() < CLOSURE
        force = run.wrenches[k, part][:3]
        np.testing.assert_allclose(head - tail, force * metres / newtons, rtol=1e-9)


def test_squeeze_arrows_do_not_meet(run):
    """The internal (squeezing) forces point at each other along the grasp line: the
    chosen scale keeps each arrow under half the grasp points' distance (issue 12: no
    arrow hidden under another)."""
    figure = frame_figure_3d(run, MECH, time=0.03, arrows="internal")
    assert "internal force (left)" in [t.get_text() for t in figure.legends[0].get_texts()]
    shafts = [
        np.asarray(c._segments3d[0])
        for c in figure.axes[0].collections
        if len(getattr(c, "_segments3d", ())) == 3
    ]
    gap = np.linalg.norm(np.subtract(MECH.grasps[0].position, MECH.grasps[1].position))
    for shaft in shafts:
        assert 0.2 * gap < np.linalg.norm(shaft[1] - shaft[0]) < 0.5 * gap


def test_bad_input_is_one_line_and_writes_nothing(run, tmp_path):
    import dataclasses

    out = tmp_path / "bad.gif"
    short = dataclasses.replace(run, theta=run.theta[:, :6])
    nan = dataclasses.replace(run, com=np.where(np.arange(len(run.time))[:, None] == 5, np.nan, run.com))
    cases = [
        (lambda: animate_3d(run, MECH, tmp_path / "run.png"), "expected a file name ending"),
        (lambda: animate_3d(short, MECH, out), r"result.theta: expected shape \(31, 12\)"),
        (lambda: animate_3d(nan, MECH, out), "result.com: non-finite values from row 5"),
        (lambda: animate_3d(run, "mechanism", out), "expected a Mechanism3D"),
        (lambda: animate_3d(run, MECH, out, fps=0), "fps = 0"),
        (lambda: animate_3d(run, MECH, out, speed=1e-7), "expected at most 1500"),
        (lambda: animate_3d(run, MECH, out, object_size=(0.1, -1, 0.1)), "object_size"),
        (lambda: animate_3d(run, MECH, out, status="a\nb"), "one line"),
        (lambda: animate_3d(run, MECH, out, arrows="torque"), "arrows = 'torque'"),
        (lambda: animate_3d(object(), MECH, out), "expected a SimulationResult3D"),
    ]
    for call, words in cases:
        with pytest.raises((ParameterError, ShapeError), match=words) as error:
            call()
        assert "\n" not in str(error.value)
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------ the viewer
def test_viewer_items_are_the_scene(run):
    scene = scene_3d(run, MECH, samples=np.array([0, 15, 30]))
    scale = 0.01  # m per N: every arrow < 0.3 m
    for index, row in enumerate(scene.samples):
        items = viewer3d.viewer_items(scene, index, scale=scale, longest=10.0)
        start, offset = 0, 0
        for arm, segments in zip(MECH.arms, items.segments):
            frames = u.link_frames(arm, run.theta[row, start : start + arm.n_joints])
            start += arm.n_joints
            np.testing.assert_array_equal(segments[:, 0], frames.positions[:-1])
            np.testing.assert_array_equal(segments[:, 1], frames.positions[1:])
            for rotation, wxyz in zip(frames.rotations, items.frame_wxyz[offset:]):
                xyzw = np.roll(wxyz, -1)  # viser (w, x, y, z) -> (x, y, z, w)
                np.testing.assert_allclose(u.quaternion_matrix(xyzw), rotation, atol=1e-12)
            offset += len(frames.positions)
        np.testing.assert_allclose(
            u.quaternion_matrix(np.roll(items.box_wxyz, -1)), run.rotation[row], atol=1e-12
        )
        np.testing.assert_allclose(items.box_position, run.com[row], atol=1e-14)  # box at com
        for arrow, part in zip(items.arrows, MECH.constraint_slices()):
            np.testing.assert_allclose(arrow[1] - arrow[0], scale * run.wrenches[row, part][:3], rtol=1e-12)


def test_missing_viser_is_one_line(run, monkeypatch):
    monkeypatch.setitem(sys.modules, "viser", None)
    with pytest.raises(MissingDependencyError) as error:
        viewer3d.view_3d(run, MECH, block=False)
    assert str(error.value).endswith("pip install 'closedchain[viewer]'")
    assert "\n" not in str(error.value)


def test_viewer_serves_the_run_on_localhost(run):
    pytest.importorskip("viser")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(ParameterError, match="port = 70000"):
        viewer3d.view_3d(run, MECH, port=70000, block=False)
    viewer = viewer3d.view_3d(run, MECH, port=port, block=False, status=FAILED)
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as page:
            assert page.status == 200
        assert (viewer.slider.min, viewer.slider.max) == (run.time[0], run.time[-1])
        viewer.slider.value = float(run.time[-1])  # its callback moves every node
    finally:
        viewer.server.stop()
