"""Move the lock file: resolve every dependency afresh and write ``requirements/lock.txt``.

The lock is a pip constraints file (``pip install -c requirements/lock.txt ...``) that the
README's two set-up commands and ``.ci/run`` use, so that a fresh machine installs exactly
the versions the detector profile was tuned and tested on.  It covers every extra
(``test``, ``cluster``, ``serial``, ``video``, ``fast``, ``rl``, ``ros``): a constraint on a
package that an install does not ask for installs nothing.

    python experiments/update_lock.py                 # resolve in a scratch environment
    python experiments/update_lock.py --from-env .venv/bin/python   # freeze an existing one

The engine itself (``mujoco==X`` in pyproject.toml) is moved by hand first; the procedure
after a move (docs/model.md "Engine"): run the suite (``tests/test_engine_lock.py`` and
``tests/test_profiles.py`` say whether the traces moved), and when the trace digest moved,
re-tune (``experiments/tune_detector.py``, the risk scripts, ``derive_budget.py``) and record
the new engine in the profile (``provenance.engine``).
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOCK = REPO / "requirements" / "lock.txt"
EXTRAS = "test,cluster,serial,video,fast,rl,ros"


def freeze(python: str) -> list[str]:
    """``pip freeze`` of the environment of ``python``, without the editable checkout and
    pip's own packages, sorted case-insensitively."""
    out = subprocess.run(
        [python, "-m", "pip", "freeze", "--exclude-editable", "--disable-pip-version-check"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    lines = [ln.strip() for ln in out.splitlines() if ln.strip() and not ln.startswith("#")]
    return sorted((ln for ln in lines if "==" in ln), key=str.lower)


def lock_text(pins: list[str]) -> str:
    """The lock file's text: a header saying how it was made, then one pin per line."""
    header = [
        "# paddysim's lock: exact versions of every dependency (all extras), as a pip",
        "# constraints file: python3 -m pip install -c requirements/lock.txt -e '.[test]'",
        f"# resolved on CPython {platform.python_version()}, {platform.system()} "
        f'{platform.machine()}; moved with experiments/update_lock.py (docs/model.md "Engine")',
    ]
    return "\n".join([*header, *pins]) + "\n"


def resolve_fresh(extras: str) -> list[str]:
    """Install the checkout with ``extras`` into a scratch environment and freeze it."""
    with tempfile.TemporaryDirectory(prefix="paddysim-lock-") as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        python = str(venv / "bin" / "python")
        subprocess.run(
            [python, "-m", "pip", "install", "-q", "-e", f"{REPO}[{extras}]"], check=True
        )
        return freeze(python)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--from-env",
        metavar="PYTHON",
        default=None,
        help="freeze the environment of this interpreter instead of resolving",
    )
    parser.add_argument("--extras", default=EXTRAS, help=f"extras to resolve (default {EXTRAS})")
    args = parser.parse_args(argv)
    pins = freeze(args.from_env) if args.from_env else resolve_fresh(args.extras)
    old = set(LOCK.read_text(encoding="utf-8").splitlines()) if LOCK.exists() else set()
    LOCK.parent.mkdir(exist_ok=True)
    tmp = LOCK.with_suffix(".txt.part")
    tmp.write_text(lock_text(pins), encoding="utf-8")
    tmp.replace(LOCK)
    changed = [p for p in pins if p not in old]
    print(f"wrote {LOCK.relative_to(REPO)}: {len(pins)} pins, {len(changed)} new or moved")
    for pin in changed:
        print(f"  {pin}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
