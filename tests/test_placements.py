"""The outer loop's pole placements kept on disk (control/_placements.py): read back bit for
bit, used without python-control, ignored when they cannot be trusted."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from closedchain.control import OuterLoop, _placements, triple_integrator_gains

POLES = (-12.0 + 0j, -70.0 + 40j, -70.0 - 40j)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder and no placement remembered in this process."""
    monkeypatch.setenv("CLOSEDCHAIN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(_placements, "_memory", {})
    return tmp_path / "pole_placements.json"


def test_a_loop_built_again_gets_the_placed_gains_bit_for_bit_without_python_control(cache, monkeypatch):
    placed = triple_integrator_gains(POLES)
    first = OuterLoop(position_poles=POLES)
    assert first.position_gains.tobytes() == placed.tobytes()
    assert cache.exists()
    monkeypatch.setattr(_placements, "_memory", {})  # a new process: only the file
    monkeypatch.setitem(sys.modules, "control", None)  # `import control` now fails
    again = OuterLoop(position_poles=POLES)
    assert again.position_gains.tobytes() == placed.tobytes()
    gains = again.channel_gains(2, 2)
    assert gains.k0.tobytes() == np.full(2, placed[0]).tobytes()
    with pytest.raises(ImportError):  # the guard above is real
        OuterLoop(position_poles=(-13.0 + 0j, -70.0 + 40j, -70.0 - 40j))


@pytest.mark.parametrize("kind", ["malformed", "other versions", "not floats"])
def test_a_file_that_cannot_be_trusted_is_placed_again(cache, kind):
    """Garbage, another version's gains (here: wrong ones) or non-floats: placed again,
    and the file rewritten with the placement."""
    versions, key = _placements._current_versions(), _placements._key(POLES)
    cache.write_text(
        {
            "malformed": "not json",
            "other versions": json.dumps(
                {"versions": {**versions, "control": "0.0"}, "gains": {key: [1.0, 2.0, 3.0]}}
            ),
            "not floats": json.dumps({"versions": versions, "gains": {key: ["1", "2", "3"]}}),
        }[kind]
    )
    assert _placements.recall(POLES) is None
    loop = OuterLoop(position_poles=POLES)
    assert loop.position_gains.tobytes() == triple_integrator_gains(POLES).tobytes()
    document = json.loads(cache.read_text())
    assert document["versions"] == versions
    assert document["gains"][key] == list(loop.position_gains)


def test_poles_that_do_not_place_are_not_kept(cache):
    with pytest.raises(Exception, match="negative real part"):
        OuterLoop(position_poles=(1.0, -2.0, -3.0))
    assert not cache.exists()
