"""The example GitHub Actions workflow (docs/ci/paddysim-score.yml, issue 27 item 5), run
locally: every ``run:`` step but the install in a shell as the runner runs it, the cache,
restore, save and upload actions emulated on local directories, on a tiny sweep.

Three runs: a push to main (the sweep simulated, its score kept as the baseline), a pull
request (the sweep restored from the cache and not simulated again, the score compared
with main's: exit 0), and a pull request against a doctored better baseline (the score
step fails, the JUnit report says why, the reports are uploaded anyway)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from paddysim.sweep.cache_key import KEY_PREFIX

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

ROOT = Path(__file__).resolve().parents[1]
WORKFLOW = ROOT / "docs" / "ci" / "paddysim-score.yml"
#: The tiny sweep of the local runs: two trials (instead of the CI budget sweep's 16).
TINY_SWEEP = "--heights 0,50 --trials 1 --seed 40000 --run-up 100,800"
#: A budget the tiny sweep holds (its point is the plumbing, not the detector).
TINY_BUDGET = (
    '[paper]\nmode = "offline"\nmin_detection_rate = 0.0\nmax_false_alarms_per_trial = 5\n'
)


def _workflow() -> dict:
    return yaml.safe_load(WORKFLOW.read_text())


def _steps() -> list[dict]:
    return _workflow()["jobs"]["score"]["steps"]


def test_the_workflow_installs_with_the_lock_file_and_uploads_its_report() -> None:
    wf = _workflow()
    steps = _steps()
    install = [s for s in steps if s.get("name") == "Install"]
    assert len(install) == 1
    assert "-c requirements/lock.txt" in install[0]["run"] and ".[test]" in install[0]["run"]
    uses = [s.get("uses", "").split("@")[0] for s in steps]
    for action in ("actions/cache", "actions/cache/restore", "actions/cache/save"):
        assert action in uses
    upload = next(s for s in steps if s.get("uses", "").startswith("actions/upload-artifact"))
    assert upload["if"] == "always()"
    assert (ROOT / wf["env"]["BUDGET"]).is_file()
    for s in steps:  # run steps use env variables only: runnable by any shell
        assert "${{" not in s.get("run", ""), s["name"]


class _Runner:
    """Runs the workflow's job on this machine (see the module docstring)."""

    def __init__(self, work: Path, env: dict[str, str], caches: Path, artifacts: Path):
        self.work, self.env, self.caches, self.artifacts = work, env, caches, artifacts
        self.outputs: dict[str, dict[str, str]] = {}
        self.logs: dict[str, subprocess.CompletedProcess] = {}

    def expand(self, text: str, context: dict[str, str]) -> str:
        def value(match: re.Match) -> str:
            expr = match.group(1).strip()
            if expr.startswith("env."):
                return self.env[expr[4:]]
            if expr == "github.sha":
                return context["sha"]
            step = re.fullmatch(r"steps\.([\w-]+)\.outputs\.(\w+)", expr)
            assert step is not None, f"expression not emulated: {expr}"
            return self.outputs[step.group(1)][step.group(2)]

        return re.sub(r"\$\{\{(.*?)\}\}", value, str(text))

    def _cache_dir(self, key: str) -> Path:
        return self.caches / key

    def restore(self, path: str, key: str, restore_keys: str | None) -> bool:
        hit = self._cache_dir(key)
        if not hit.is_dir() and restore_keys:
            found = sorted(p for p in self.caches.iterdir() if p.name.startswith(restore_keys))
            hit = found[-1] if found else hit
        if not hit.is_dir():
            return False
        target = self.work / path
        src = hit / "content"
        if src.is_dir():
            shutil.copytree(src, target, dirs_exist_ok=True)
        else:
            shutil.copy2(src, target)
        return True

    def save(self, path: str, key: str) -> None:
        dest = self._cache_dir(key)
        if dest.exists():
            return  # caches are immutable
        dest.mkdir(parents=True)
        src = self.work / path
        if src.is_dir():
            shutil.copytree(src, dest / "content")
        else:
            shutil.copy2(src, dest / "content")

    def run_job(self, ref: str, sha: str) -> list[tuple[str, str]]:
        """(step name, "ok" | "failed" | "skipped") of every step, in order."""
        context = {"ref": ref, "sha": sha}
        failed = False
        post: list = []
        results = []
        for i, step in enumerate(_steps()):
            name = step.get("name") or step.get("uses")
            cond = step.get("if")
            if cond is None:
                run = not failed
            elif cond == "always()":
                run = True
            elif cond == "github.ref == 'refs/heads/main'":
                run = not failed and ref == "refs/heads/main"
            else:
                raise AssertionError(f"if: {cond} not emulated")
            if not run or name == "Install":  # the environment is already installed
                results.append((name, "skipped"))
                continue
            ok = self._step(step, name, i, context, post)
            failed = failed or not ok
            results.append((name, "ok" if ok else "failed"))
        if not failed:
            for action in post:
                action()
        return results

    def _step(self, step: dict, name: str, i: int, context: dict, post: list) -> bool:
        uses = step.get("uses", "").split("@")[0]
        with_ = {k: self.expand(v, context) for k, v in (step.get("with") or {}).items()}
        if uses in ("actions/checkout", "actions/setup-python"):
            return True
        if uses == "actions/cache":
            self.restore(with_["path"], with_["key"], with_.get("restore-keys"))
            post.append(lambda: self.save(with_["path"], with_["key"]))
            return True
        if uses == "actions/cache/restore":
            self.restore(with_["path"], with_["key"], with_.get("restore-keys"))
            return True
        if uses == "actions/cache/save":
            self.save(with_["path"], with_["key"])
            return True
        if uses == "actions/upload-artifact":
            shutil.copytree(self.work / with_["path"], self.artifacts / with_["name"])
            return True
        assert "run" in step, f"step {name}: {uses} not emulated"
        output = self.work / f".output{i}"
        output.write_text("")
        env = {**self.env, "GITHUB_OUTPUT": str(output)}
        proc = subprocess.run(
            ["bash", "--noprofile", "--norc", "-eo", "pipefail", "-c", step["run"]],
            cwd=self.work,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        self.logs[name] = proc
        if "id" in step:
            pairs = [line.split("=", 1) for line in output.read_text().splitlines() if "=" in line]
            self.outputs[step["id"]] = dict(pairs)
        return proc.returncode == 0


@pytest.fixture(scope="module")
def runner(tmp_path_factory) -> _Runner:
    base = tmp_path_factory.mktemp("workflow")
    work, caches, artifacts = base / "work", base / "caches", base / "artifacts"
    for d in (work, caches, artifacts):
        d.mkdir()
    (base / "tiny_budget.toml").write_text(TINY_BUDGET)
    env = {
        **{k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)},
        **{k: str(v) for k, v in _workflow()["env"].items()},
        "SWEEP_ARGS": TINY_SWEEP,
        "BUDGET": str(base / "tiny_budget.toml"),
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
        "PYTHONPATH": str(ROOT / "src"),
        "GITHUB_STEP_SUMMARY": str(base / "step_summary.md"),
    }
    return _Runner(work, env, caches, artifacts)


def _fresh_checkout(runner: _Runner) -> None:
    """A new job: nothing of the previous one on the runner but the caches."""
    for p in runner.work.iterdir():
        shutil.rmtree(p) if p.is_dir() else p.unlink()
    shutil.rmtree(runner.artifacts)
    runner.artifacts.mkdir()


def test_the_workflow_runs_end_to_end(runner) -> None:
    _fresh_checkout(runner)
    steps = dict(runner.run_job("refs/heads/main", "a" * 40))
    assert all(v in ("ok", "skipped") for v in steps.values()), steps | {
        n: p.stderr[-2000:] for n, p in runner.logs.items() if p.returncode
    }
    assert steps["Install"] == "skipped"
    key = runner.outputs["sweep-key"]["key"]
    assert key.startswith(KEY_PREFIX)
    sweep_log = runner.logs["Simulate the trials the cache lacks"].stdout
    assert "2 run, 0 skipped" in sweep_log
    score = json.loads((runner.artifacts / "paddysim-score" / "score.json").read_text())
    assert score["trials"] == 2 and "baseline" not in score  # main's first run
    assert (runner.caches / key).is_dir()  # the sweep saved under its key
    assert any(p.name.startswith(f"paddysim-score-main-{key}-") for p in runner.caches.iterdir())
    summary = Path(runner.env["GITHUB_STEP_SUMMARY"]).read_text()
    assert "## paddysim score: passed" in summary

    # a pull request: the sweep comes from the cache, the score is compared with main's
    _fresh_checkout(runner)
    steps = dict(runner.run_job("refs/pull/7/merge", "b" * 40))
    assert steps["Score against the budget and the baseline"] == "ok"
    assert steps["Keep this score as the baseline of later runs"] == "skipped"
    assert "0 run, 2 skipped" in runner.logs["Simulate the trials the cache lacks"].stdout
    score = json.loads((runner.artifacts / "paddysim-score" / "score.json").read_text())
    assert score["baseline"]["regressions"] == 0 and score["baseline"]["changes"]

    # a pull request that made a budgeted metric worse than main's
    saved = next(p for p in runner.caches.iterdir() if p.name.startswith("paddysim-score-main-"))
    base = json.loads((saved / "content").read_text())
    base["methods"][0]["false_alarms_per_trial"] -= 0.5
    (saved / "content").write_text(json.dumps(base))
    _fresh_checkout(runner)
    steps = dict(runner.run_job("refs/pull/8/merge", "c" * 40))
    assert steps["Score against the budget and the baseline"] == "failed"
    assert steps["Upload the reports"] == "ok"
    report = runner.artifacts / "paddysim-score"
    suite = ET.parse(report / "score.xml").getroot().find("testsuite")
    failures = [c.find("failure") for c in suite.findall("testcase")]
    messages = [f.get("message") for f in failures if f is not None]
    assert len(messages) == 1 and "false_alarms_per_trial" in messages[0]
    assert "**worse**" in (report / "summary.md").read_text()
