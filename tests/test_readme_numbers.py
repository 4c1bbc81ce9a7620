"""The README's main job prints the numbers its caption quotes, on the locked install.

The test runs the README's own command line (parsed from its first code block, the
output paths moved to a temporary directory) and compares each number of the caption under
the figure with what the commands print.  When the physics or the detector changes, the
caption is regenerated from a fresh run, not edited by hand.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest

from paddysim import cli

README = Path(__file__).resolve().parents[1] / "README.md"
pytestmark = pytest.mark.sim


def _main_job() -> list[list[str]]:
    """The ``paddysim`` commands of the README's main job, as argument lists."""
    text = README.read_text(encoding="utf-8")
    line = next(ln for ln in text.splitlines() if "paddysim simulate" in ln and "pip install" in ln)
    parts = [shlex.split(p) for p in line.split("&&")]
    return [p[1:] for p in parts if p and p[0] == "paddysim"]


def _caption() -> dict[str, float | None]:
    text = " ".join(README.read_text(encoding="utf-8").split())
    patterns = {
        "run_up_mm": r"run-up drawn from the seed, (\d+) mm",
        "t_collision": r"collision estimated at ([\d.]+) s",
        "t_decision": r"decided at ([\d.]+) s",
        "t_contact": r"true contact ([\d.]+) s",
        "p_stranded": r"p_stranded ([\d.]+) at",
        "t_risk": r"p_stranded [\d.]+ at ([\d.]+) s",
        "paper_offline": r"offline, puts it at ([\d.]+) s",
    }
    out: dict[str, float | None] = {}
    for key, pattern in patterns.items():
        match = re.search(pattern, text)
        assert match, f"README caption lost its {key} ({pattern})"
        out[key] = float(match.group(1))
    out["strands"] = float("this robot strands" in text)
    assert out["strands"] or "this robot crosses" in text, "README caption lost its outcome"
    never = '"stranded now" never' in text
    match = re.search(r'"stranded now" at ([\d.]+) s', text)
    assert never or match, "README caption lost its stranded-now time"
    out["t_stranded"] = None if never else float(match.group(1))
    return out


def _run(argv: list[str], capsys) -> dict:
    assert cli.main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_main_job_prints_the_caption(tmp_path, capsys) -> None:
    simulate, detect = _main_job()
    assert simulate[0] == "simulate" and detect[0] == "detect"
    moved = [str(tmp_path / Path(a).name) if a.startswith("out/") else a for a in simulate]
    trial = _run(moved, capsys)
    mcap = next(a for a in moved if a.endswith(".mcap"))
    detect = [mcap if a.endswith(".mcap") else a for a in detect]
    plot = detect.index("--plot")
    detect[plot + 1] = str(tmp_path / Path(detect[plot + 1]).name)
    online = _run(detect, capsys)
    paper = _run(["detect", mcap, "--method", "paper", "--mode", "offline"], capsys)

    cap = _caption()
    assert round(trial["run_up_mm"]) == cap["run_up_mm"]
    assert f"{trial['t_contact_s']:.2f}" == f"{cap['t_contact']:.2f}"
    assert trial["stranded"] == bool(cap["strands"])
    first = online["detections"][0]
    assert f"{first['t_collision_s']:.2f}" == f"{cap['t_collision']:.2f}"
    assert f"{first['t_decision_s']:.2f}" == f"{cap['t_decision']:.2f}"
    assert f"{first['p_stranded']:.2f}" == f"{cap['p_stranded']:.2f}"
    assert f"{first['t_risk_s']:.2f}" == f"{cap['t_risk']:.2f}"
    if cap["t_stranded"] is None:
        assert online["t_stranded_s"] is None
    else:
        assert f"{online['t_stranded_s']:.2f}" == f"{cap['t_stranded']:.2f}"
    assert f"{paper['detections'][0]['t_collision_s']:.2f}" == f"{cap['paper_offline']:.2f}"
    assert (tmp_path / "trial50.png").stat().st_size > 0
