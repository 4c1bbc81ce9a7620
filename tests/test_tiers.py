"""The test tiers hold (docs/testing.md): a test that steps MuJoCo without the ``sim``
marker fails, a marked one passes, and a ``slow`` test without ``sim`` is refused.

Runs a small pytest session in a subprocess on a copy of ``tests/conftest.py``, with the
project's markers, so the check is the one the suite itself runs under.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.sim

STEPPING = """
import mujoco
import pytest

XML = "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>"


def _step():
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    assert data.time > 0.0


def test_unmarked_steps():
    _step()


@pytest.mark.sim
def test_marked_steps():
    _step()


def test_no_physics():
    assert 1 + 1 == 2
"""

INI = """[pytest]
addopts = -p no:cacheprovider --strict-markers
markers =
    slow: long physics runs
    sim: runs MuJoCo trials
"""


def _session(tmp_path: Path, body: str, *args: str) -> subprocess.CompletedProcess[str]:
    shutil.copy(ROOT / "tests" / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "pytest.ini").write_text(INI)
    (tmp_path / "test_probe.py").write_text(body)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-rA", *args, str(tmp_path)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_an_unmarked_test_that_steps_mujoco_fails(tmp_path: Path) -> None:
    run = _session(tmp_path, STEPPING)
    out = run.stdout + run.stderr
    assert run.returncode == 1, out
    assert "test_unmarked_steps steps MuJoCo (mujoco.mj_step) but is not marked sim" in out
    assert "PASSED test_probe.py::test_marked_steps" in out
    assert "PASSED test_probe.py::test_no_physics" in out
    assert "test_marked_steps steps MuJoCo" not in out and "test_no_physics steps" not in out


def test_slow_without_sim_is_refused(tmp_path: Path) -> None:
    body = "import pytest\n\n\n@pytest.mark.slow\ndef test_long():\n    assert True\n"
    run = _session(tmp_path, body)
    out = run.stdout + run.stderr
    assert run.returncode != 0, out
    assert "marked slow but not sim: test_probe.py::test_long" in out
