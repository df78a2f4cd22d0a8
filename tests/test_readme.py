"""The README's Python examples run as written, and say what the README says they say."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_the_readme_has_its_examples():
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_example_runs(index, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # write_csv writes where the example is run
    namespace: dict = {}
    exec(compile(BLOCKS[index], f"README.md python block {index + 1}", "exec"), namespace)
    printed = capsys.readouterr().out
    # each example prints its run's status first; the README's comment says which
    status = printed.split("\n")[-2 if "relative_degrees" in BLOCKS[index] else 0].split()[0]
    assert status in ("success", "out_of_tolerance"), printed
    assert f"# {status}" in BLOCKS[index], (status, printed)
    if "relative_degrees" in BLOCKS[index]:
        # the box example prints its derived relative degrees: 3 per pose coordinate, 1 per
        # internal coordinate, as the README's comment says
        assert "(3, 3, 3, 1, 1, 1)" in printed
