"""Canary for engine releases: would a newer MuJoCo (numpy, scipy, numba) change our numbers?

Creates a scratch virtual environment, installs this checkout's dependencies with the
engine packages' exact pins lifted (the newest release the registry serves, or the ones
named with ``--pin``) and every other package from the lock file, then prints, from inside
that environment: the installed versions, the trace digest of the reference trials and
whether it equals the shipped profile's (the profile still reproduces), and the paper
preset's stranding outcomes per ridge height on one sweep seed (the calibration bands of
docs/calibration.md).  ``--here`` runs the same probe in the current interpreter instead
(the locked install, for a side-by-side comparison).

    python experiments/engine_canary.py                      # newest MuJoCo, numpy, scipy
    python experiments/engine_canary.py --pin mujoco==4.2.0  # one given release
    python experiments/engine_canary.py --lift numpy --pin numpy==2.2.6
    python experiments/engine_canary.py --here               # the installed (locked) engine

Needs the package registry; takes 1-3 minutes to install and about a minute per worker
for the 28 preset trials.  Exit status 0 when the digest reproduces, 1 when it moved (the
procedure is then docs/model.md "Engine": move the lock, re-tune), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import tomllib

REPO = Path(__file__).resolve().parents[1]
LOCK = REPO / "requirements" / "lock.txt"
#: Distribution families whose pin the canary lifts by default (mujoco covers mujoco-core
#: and the other mujoco-* distributions a MuJoCo release brings along).
ENGINE_FAMILIES = ("mujoco", "numpy", "scipy", "numba")


def _name(requirement: str) -> str:
    """The normalised distribution name at the start of a requirement string."""
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    return "" if match is None else re.sub(r"[-_.]+", "-", match.group(1)).lower()


def _lifted(name: str, families: tuple[str, ...]) -> bool:
    return any(name == f or name.startswith(f + "-") for f in families)


def install_requirements(families: tuple[str, ...], pins: list[str]) -> tuple[list[str], str]:
    """The requirements to install (pyproject's dependencies and the test extra, with the
    lifted families unpinned) and the constraints text (the lock less those families)."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    deps = [*project["dependencies"], *project["optional-dependencies"]["test"]]
    pinned = {_name(p) for p in pins}
    requirements = []
    for dep in deps:
        name = _name(dep)
        if name in pinned:
            continue
        requirements.append(name if _lifted(name, families) else dep)
    requirements += pins
    lines = LOCK.read_text(encoding="utf-8").splitlines()
    kept = [
        line
        for line in lines
        if line.strip()
        and not line.startswith("#")
        and not _lifted(_name(line), families)
        and _name(line) not in pinned
    ]
    return requirements, "\n".join(kept) + "\n"


def _run_preset_trial(job: tuple[float, int]) -> tuple[float, bool, bool]:
    """One paper-preset trial (the sweep's config: the full schedule, 0.30 m run-up) at
    ``height_mm`` (mm) and ``seed``: (height, stranded, cleared)."""
    from paddysim.physics.trial_config import TrialConfig
    from paddysim.trial.run import run_trial

    height_mm, seed = job
    r = run_trial(TrialConfig(height_m=height_mm * 1e-3), seed)
    return height_mm, bool(r.summary.stranded), bool(r.summary.cleared)


def probe(seed: int, workers: int) -> dict:
    """The canary's measurements in this interpreter (see the module docstring)."""
    import paddysim  # noqa: F401  (first: asks OpenBLAS for the tuned kernels)
    from detector.profiles import load_profile
    from paddysim.engine import blas_cores
    from paddysim.paper import PAPER_OUTCOMES
    from paddysim.sweep.plan import spec_from_options
    from paddysim.trial.provenance import trace_digest
    from paddysim.trial.stamp import output_provenance

    provenance = output_provenance()
    digest = trace_digest()
    spec = spec_from_options(
        preset="paper",
        heights_mm=None,
        trials=None,
        seed=seed,
        orientation="across",
        duration_s=None,
    )
    jobs = [(p.height_mm, p.seed) for p in spec.plans()]
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(_run_preset_trial, jobs))
    outcomes: dict[str, dict[str, int]] = {}
    for height, stranded, cleared in rows:
        cell = outcomes.setdefault(f"{height:g}", {"trials": 0, "stranded": 0, "neither": 0})
        cell["trials"] += 1
        cell["stranded"] += stranded
        cell["neither"] += not (stranded or cleared)
    profile_digest = load_profile("paddysim").provenance.get("trace_digest")
    return {
        "provenance": provenance,
        "trace_digest": digest,
        "profile_trace_digest": profile_digest,
        "profile_reproduces": digest == profile_digest,
        "blas_cores": blas_cores(),
        "sweep_seed": seed,
        "paper_preset": outcomes,
        "paper": {f"{h:g}": v for h, v in PAPER_OUTCOMES.items()},
    }


def _print_probe(result: dict) -> None:
    engine = ", ".join(f"{k} {v}" for k, v in result["provenance"]["engine"].items())
    cores = ", ".join(f"{k} {v}" for k, v in result["blas_cores"].items())
    print(f"engine: {engine}; OpenBLAS kernels: {cores}")
    verdict = "reproduces" if result["profile_reproduces"] else "MOVED: re-tune"
    print(
        f"trace digest {result['trace_digest']} (profile {result['profile_trace_digest']}): "
        f"{verdict}"
    )
    print(f"paper preset, sweep seed {result['sweep_seed']}: stranded / trials (paper)")
    for height, cell in result["paper_preset"].items():
        paper = result["paper"].get(height)
        ref = "not reported" if paper is None else f"{paper[0]}/{paper[1]}"
        neither = f", {cell['neither']} neither" if cell["neither"] else ""
        print(f"  {height:>3} mm: {cell['stranded']}/{cell['trials']}{neither}   ({ref})")


def _scratch_install(families: tuple[str, ...], pins: list[str], venv: Path) -> None:
    requirements, constraints = install_requirements(families, pins)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    cfile = venv / "constraints.txt"
    cfile.write_text(constraints, encoding="utf-8")
    print(f"installing into {venv}: {' '.join(requirements)}", file=sys.stderr)
    pip = [python, "-m", "pip", "install", "-q", "--disable-pip-version-check"]
    subprocess.run([*pip, "-c", str(cfile), *requirements], check=True)
    subprocess.run([*pip, "--no-deps", "-e", str(REPO)], check=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--pin",
        action="append",
        default=[],
        metavar="SPEC",
        help="an exact requirement to install, e.g. mujoco==4.2.0 (repeatable)",
    )
    parser.add_argument(
        "--lift",
        default=",".join(ENGINE_FAMILIES),
        help="comma-separated families whose lock pin is lifted "
        f"(default {','.join(ENGINE_FAMILIES)})",
    )
    parser.add_argument("--seed", type=int, default=0, help="sweep seed of the preset trials")
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="processes for the preset trials (default: the core count)",
    )
    parser.add_argument(
        "--here",
        action="store_true",
        help="probe the current interpreter instead of a scratch install",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--keep",
        type=Path,
        default=None,
        help="make the scratch environment here and keep it (default: removed)",
    )
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    families = tuple(f.strip() for f in args.lift.split(",") if f.strip())
    if args.here:
        result = probe(args.seed, args.workers)
    else:
        with tempfile.TemporaryDirectory(prefix="paddysim-canary-") as tmp:
            venv = args.keep if args.keep is not None else Path(tmp) / "venv"
            _scratch_install(families, args.pin, venv)
            cmd = [
                str(venv / "bin" / "python"),
                __file__,
                "--here",
                "--json",
                "--seed",
                str(args.seed),
                "--workers",
                str(args.workers),
            ]
            done = subprocess.run(cmd, capture_output=True, text=True)  # exit 1: digest moved
            if done.returncode not in (0, 1):
                sys.stderr.write(done.stderr)
                return 2
            result = json.loads(done.stdout)
    if args.json:
        print(json.dumps(result))
    else:
        _print_probe(result)
    return 0 if result["profile_reproduces"] else 1


if __name__ == "__main__":
    sys.exit(main())
