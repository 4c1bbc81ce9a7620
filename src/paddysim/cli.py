"""The ``paddysim`` command line: one entry point, one module per subcommand.

Each module in :mod:`paddysim.commands` exposes ``add_parser(subparsers)`` (registers
its subcommand and sets ``func`` to a ``run(args) -> int``).  Exit codes: 0 success,
1 internal error (or, for ``score``, a limit missed), 2 bad input, usage or an
operating-system error (disk full, permission, name too long: one line naming the file,
never a traceback).

Start-up: :func:`main` imports only the module of the subcommand named on the command
line (``paddysim --version`` none), and each command module imports what its run needs
only after its arguments parsed, so ``--version`` and ``--help`` do not wait for MuJoCo,
SciPy, Matplotlib or the detector (``experiments/bench_startup.py``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from detector.text import printable
from paddysim.engine import engine_mismatch
from paddysim.errors import UsageError

#: What ``paddysim --help`` opens with.
DESCRIPTION = (
    "Simulate a small paddy-field robot driving into soft ridges (MuJoCo), detect its "
    "collisions from IMU recordings, and score detectors against the true contact times."
)

#: Subcommand modules, in the order ``paddysim --help`` lists them.
COMMANDS = ("simulate", "sweep", "detect", "score", "fit-profile", "replicate", "policy")


class _VersionAction(argparse.Action):
    """``--version``: the package, its commit, the engine, the physics fingerprint and the
    profile's trace digest (computed only when asked for)."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, help=kwargs.get("help"))  # type: ignore[arg-type]

    def __call__(self, parser, namespace, values, option_string=None) -> None:  # type: ignore[no-untyped-def]
        from paddysim.trial.stamp import version_text

        print(version_text())  # stdout, as argparse's own version action
        parser.exit(0)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit 2 (argparse's own convention)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"paddysim: error: {message}\n")


def build_parser(commands: tuple[str, ...] = COMMANDS) -> argparse.ArgumentParser:
    """Return the top-level parser with the subcommands ``commands`` (default: all)."""
    parser = _Parser(prog="paddysim", description=DESCRIPTION)
    parser.add_argument(
        "--version",
        action=_VersionAction,
        help="print the version, the git commit, the engine (MuJoCo, numpy, ...), the physics "
        "fingerprint and the detector profile's trace digest, and exit",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in commands:
        importlib.import_module(f"paddysim.commands.{name.replace('-', '_')}").add_parser(sub)
    return parser


def os_error_line(exc: OSError) -> str:
    """``exc`` as one line naming its file(s): ``FILE: why`` (``SRC -> DST: why``)."""
    why = exc.strerror or " ".join(str(exc).split()) or type(exc).__name__
    if exc.filename is None:
        return f"{why} ({type(exc).__name__})"
    names = os.fsdecode(exc.filename)
    if exc.filename2 is not None:
        names += f" -> {os.fsdecode(exc.filename2)}"
    return f"{names}: {why}"


def _needed_commands(argv: list[str]) -> tuple[str, ...]:
    """The subcommands whose parsers a parse of ``argv`` needs: the one named (the first
    word that is not an option: the top level's options take no value), none for a
    ``--version`` before any command, else all (``--help``, usage errors list them)."""
    for word in argv:
        if word in ("--", "-h", "--help"):
            break
        if word == "--version":
            return ()
        if not word.startswith("-"):
            return (word,) if word in COMMANDS else COMMANDS
    return COMMANDS


def main(argv: list[str] | None = None) -> int:
    """Run the CLI in-process and return its exit code (tests call this directly)."""
    words = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_needed_commands(words))
    try:
        args = parser.parse_args(words)
    except SystemExit as exc:  # --help, --version and usage errors: return argparse's code
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    mismatch = engine_mismatch()
    if mismatch is not None:  # one line, and the command still runs (engines may be compared)
        print(f"paddysim: warning: {mismatch}", file=sys.stderr)
    try:
        return int(args.func(args))
    except UsageError as exc:  # messages may quote a file's bytes: escape control characters
        print(f"paddysim: error: {printable(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:  # disk full, name too long, permission...: the file and why
        print(f"paddysim: error: {printable(os_error_line(exc))}", file=sys.stderr)
        return 2
    except MemoryError:
        print(
            "paddysim: error: out of memory (the input is too long for this machine)",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print("paddysim: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # last line of defence: one line, exit 1
        text = printable(" ".join(str(exc).split()))
        print(f"paddysim: internal error: {type(exc).__name__}: {text}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
