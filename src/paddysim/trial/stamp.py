"""The provenance stamp of an output: which code, engine and physics a number came from.

:func:`output_provenance` is the ``provenance`` object of every ``--json`` output, of the
sweep record (``sweep.json``), of score reports, of the replicate report and of a
simulated trial file's ``paddysim.provenance`` metadata record; :func:`physics_fingerprint`
is the hash that keys the trial cache and the tuned profile (:mod:`paddysim.trial.provenance`).
"""

from __future__ import annotations
import __future__

import ast
import builtins
import copy
import functools
import hashlib
import importlib
import importlib.util
import json
import sys
import tokenize
import types
from dataclasses import asdict
from pathlib import Path
from typing import Any

from detector.profile_provenance import builtin_provenance
from paddysim import __version__
from paddysim.engine import (
    TRACE_ENGINE,
    engine_versions,
    git_commit,
    installed_version,
    tuned_engine,
)
from paddysim.physics.trial_config import TrialConfig

#: The modules whose source is part of the fingerprint (the ridge and the outcome rules).
FINGERPRINT_MODULES = ("paddysim.physics.ridge", "paddysim.trial.outcome")
#: The module that defines the models directory (``MODELS_DIR``, next to it).
_SCENE_MODULE = "paddysim.physics.scene"
#: Where the outcome thresholds are defined (module, dataclass).
_OUTCOME_PARAMS = ("paddysim.trial.outcome", "OutcomeParams")


def physics_fingerprint() -> str:
    """SHA-256 (hex, 16 chars) of what defines a simulated trial's physics: the MJCF files,
    the scene / trial / outcome dataclass defaults, the ridge and outcome code and the
    installed MuJoCo version (another release integrates the same model differently).

    Computed without importing MuJoCo or numpy (``paddysim --version`` stays fast): the
    sources and the models directory are found with :func:`importlib.util.find_spec`, the
    outcome defaults are read from the source (:func:`outcome_defaults`); the value is the
    one the imported modules give (``tests/test_provenance.py`` checks both).
    """
    h = hashlib.sha256()
    h.update(f"{TRACE_ENGINE}=={installed_version(TRACE_ENGINE)}".encode())
    for path in sorted(models_dir().glob("*.xml")):
        h.update(path.name.encode() + path.read_bytes())
    defaults = {
        "trial": TrialConfig().to_dict(),
        "outcome": outcome_defaults(),
    }
    h.update(json.dumps(defaults, sort_keys=True, default=str).encode())
    for name in FINGERPRINT_MODULES:
        h.update(module_source(name).encode())
    return h.hexdigest()[:16]


def _origin(module: str) -> Path:
    """The source file of ``module``, found without running it (its parent packages are
    imported: paddysim's are light)."""
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError(f"no source for {module}")
    return Path(spec.origin)


def models_dir() -> Path:
    """The MJCF directory, ``paddysim.physics.scene.MODELS_DIR`` (``models/`` beside the
    scene module), without importing the scene (which imports MuJoCo)."""
    return _origin(_SCENE_MODULE).resolve().parent / "models"


def module_source(module: str) -> str:
    """The text of ``module``'s source file as :func:`inspect.getsource` gives it for the
    imported module (decoded as Python reads it, universal newlines, a final newline),
    read without importing it."""
    with tokenize.open(_origin(module)) as f:
        text = f.read()
    return text if not text or text.endswith("\n") else text + "\n"


def outcome_defaults() -> dict[str, Any]:
    """``asdict(OutcomeParams())``: the outcome thresholds' defaults.

    Read from ``paddysim/trial/outcome.py``'s source (:func:`_dataclass_from_source`)
    rather than by importing it, which would import the ridge and MuJoCo; should the
    definition ever need more than that reading handles, the module is imported instead.
    """
    try:
        return asdict(_dataclass_from_source(*_OUTCOME_PARAMS)())
    except _NotStatic:
        module, name = _OUTCOME_PARAMS
        return asdict(getattr(importlib.import_module(module), name)())


class _NotStatic(Exception):
    """A definition that :func:`_dataclass_from_source` cannot evaluate from the source."""


@functools.cache
def _tree(module: str) -> ast.Module:
    return ast.parse(module_source(module), filename=str(_origin(module)))


def _static_value(module: str, name: str, depth: int = 0) -> Any:
    """The value of ``module``'s top-level ``name``, evaluated from the source alone: a
    single top-level assignment whose expression uses literals, other such names and
    names imported from modules outside paddysim and the detector (imported for real);
    a name imported from a project module is looked up there the same way."""
    if depth > 20:
        raise _NotStatic(f"{module}.{name}: too deep")
    bindings = []
    for node in _tree(module).body:
        if isinstance(node, ast.ImportFrom) and any(
            (a.asname or a.name) == name for a in node.names
        ):
            bindings.append(node)
        elif isinstance(node, ast.Import) and any(
            (a.asname or a.name.partition(".")[0]) == name for a in node.names
        ):
            bindings.append(node)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            if node.name == name:
                bindings.append(node)
        elif any(
            isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store) and n.id == name
            for n in ast.walk(node)
        ):
            bindings.append(node)
    if len(bindings) != 1:
        raise _NotStatic(f"{module}.{name}: bound {len(bindings)} times at the top level")
    node = bindings[0]
    if isinstance(node, ast.ImportFrom):
        if node.level or node.module is None:
            raise _NotStatic(f"{module}.{name}: relative import")
        alias = next(a for a in node.names if (a.asname or a.name) == name)
        return _imported(node.module, alias.name, depth)
    if isinstance(node, ast.Import):
        alias = next(a for a in node.names if (a.asname or a.name.partition(".")[0]) == name)
        if _is_project(alias.name):
            raise _NotStatic(f"{module}.{name}: a project module")
        return importlib.import_module(alias.name if alias.asname else name)
    if isinstance(node, ast.Assign) and len(node.targets) == 1:
        expr = node.value
    elif isinstance(node, ast.AnnAssign) and node.value is not None:
        expr = node.value
    else:
        raise _NotStatic(f"{module}.{name}: not a plain assignment")
    if not isinstance(node.targets[0] if isinstance(node, ast.Assign) else node.target, ast.Name):
        raise _NotStatic(f"{module}.{name}: not a plain assignment")
    env = _names_for(module, expr, depth)
    return eval(compile(ast.Expression(expr), module, "eval"), env)


def _is_project(module: str) -> bool:
    return module.partition(".")[0] in ("paddysim", "detector")


def _imported(module: str, name: str, depth: int) -> Any:
    """``from module import name``: a project module's name read from its source, any
    other module imported for real."""
    if _is_project(module):
        return _static_value(module, name, depth + 1)
    return getattr(importlib.import_module(module), name)


def _names_for(module: str, node: ast.AST, depth: int) -> dict[str, Any]:
    """The globals that evaluating ``node`` (an expression or a class) in ``module`` needs."""
    env: dict[str, Any] = {"__builtins__": builtins}
    skip = _annotation_names(node)  # strings under ``from __future__ import annotations``
    # names bound under ``node`` (fields, locals): not the module's
    local = {n.id for n in ast.walk(node) if isinstance(n, ast.Name) and not _loads(n)}
    for n in ast.walk(node):
        if id(n) in skip or not isinstance(n, ast.Name) or not _loads(n) or n.id in local:
            continue
        if n.id not in env and not hasattr(builtins, n.id):
            try:
                env[n.id] = _static_value(module, n.id, depth + 1)
            except _NotStatic:
                if not _in_function(node, n):
                    raise
                # a name used only inside a method (a local, or one the method needs when
                # called): left out; a call that needs it fails and falls back
    return env


def _loads(name: ast.Name) -> bool:
    return isinstance(name.ctx, ast.Load)


def _annotation_names(root: ast.AST) -> set[int]:
    """The ids of the nodes inside annotations under ``root`` (never evaluated)."""
    notes: list[ast.AST] = []
    for n in ast.walk(root):
        if isinstance(n, ast.AnnAssign):
            notes.append(n.annotation)
        elif isinstance(n, ast.arg) and n.annotation is not None:
            notes.append(n.annotation)
        elif isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.returns is not None:
            notes.append(n.returns)
    return {id(m) for note in notes for m in ast.walk(note)}


def _in_function(root: ast.AST, target: ast.AST) -> bool:
    """``target`` lies inside a function definition under ``root``."""
    for n in ast.walk(root):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)) and any(
            m is target for m in ast.walk(n)
        ):
            return True
    return False


def _dataclass_from_source(module: str, name: str) -> type:
    """The dataclass ``name`` of ``module``, built by running only its definition (with
    the module's ``from __future__ import annotations``) in a namespace of the names it
    uses (:func:`_static_value`); raises :class:`_NotStatic` when that does not work."""
    try:
        node = next(n for n in _tree(module).body if isinstance(n, ast.ClassDef) and n.name == name)
        # dataclasses looks the class's module up in sys.modules (string annotations):
        # a module of its own, there while the definition runs
        home = types.ModuleType(f"{module}.<source>")
        home.__dict__.update(_names_for(module, node, 0))
        code = compile(
            ast.Module(body=[node], type_ignores=[]),
            str(_origin(module)),
            "exec",
            flags=__future__.annotations.compiler_flag,
            dont_inherit=True,
        )
        sys.modules[home.__name__] = home
        try:
            exec(code, home.__dict__)
        finally:
            del sys.modules[home.__name__]
        env = home.__dict__
        cls = env[name]
        cls()  # its defaults construct (a __post_init__ that needs more falls back)
        return cls
    except _NotStatic:
        raise
    except Exception as exc:  # NameError and the like: the reading does not cover it
        raise _NotStatic(f"{module}.{name}: {type(exc).__name__}: {exc}") from exc


def output_provenance() -> dict[str, Any]:
    """Where an output came from (the ``provenance`` object of every ``--json`` output, the
    sweep record, score reports, the replicate report and simulated trial files).

    Keys: ``paddysim`` (version), ``git_commit`` (None outside a checkout), ``engine``
    (installed versions, :func:`paddysim.engine.engine_versions`), ``physics_fingerprint``,
    and ``profile``: the shipped detector profile's ``trace_digest``,
    ``physics_fingerprint`` and ``engine`` (what it was tuned on).
    """
    return {
        "paddysim": __version__,
        "git_commit": git_commit(),
        "engine": engine_versions(),
        "physics_fingerprint": physics_fingerprint(),
        "profile": copy.deepcopy(_profile_stamp()),
    }


@functools.cache
def _profile_stamp() -> dict[str, Any]:
    """What the shipped profile was tuned on (read once per process)."""
    prov = builtin_provenance("paddysim")
    return {
        "trace_digest": prov.get("trace_digest"),
        "physics_fingerprint": prov.get("physics_fingerprint"),
        "engine": tuned_engine(),
    }


def provenance_columns(provenance: dict[str, Any] | None = None) -> dict[str, str]:
    """:func:`output_provenance` as flat CSV columns (the same value in every row):
    ``paddysim_version, git_commit, engine_<name>..., physics_fingerprint,
    profile_trace_digest``; a missing value is an empty cell."""
    p = output_provenance() if provenance is None else provenance
    cols = {"paddysim_version": p["paddysim"], "git_commit": p["git_commit"] or ""}
    cols.update({f"engine_{name}": v for name, v in p["engine"].items()})
    cols["physics_fingerprint"] = p["physics_fingerprint"]
    cols["profile_trace_digest"] = p["profile"]["trace_digest"] or ""
    return cols


def version_text(provenance: dict[str, Any] | None = None) -> str:
    """The text of ``paddysim --version`` (from :func:`output_provenance` by default)."""
    p = output_provenance() if provenance is None else provenance
    commit = f" (git {p['git_commit']})" if p["git_commit"] else ""
    engine = ", ".join(f"{k} {v}" for k, v in p["engine"].items())
    profile = p["profile"]
    tuned = ", ".join(f"{k} {v}" for k, v in profile["engine"].items()) or "not recorded"
    return (
        f"paddysim {p['paddysim']}{commit}\n"
        f"engine: {engine}\n"
        f"physics fingerprint: {p['physics_fingerprint']}\n"
        f"detector profile: trace digest {profile['trace_digest']}, tuned on {tuned}"
    )
