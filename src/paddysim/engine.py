"""Which engine a number came from, and whether it is the one the project is tuned on.

A simulated trace depends on the MuJoCo release (4.0.1, 4.1.0 and 4.2.0 give three
different reference traces, docs/model.md "Engine") and on the kernels OpenBLAS picks for
the CPU (the buoyancy's small matrix products go through BLAS: on an AVX-512 CPU OpenBLAS
picks its SkylakeX kernels, which round differently from the Haswell kernels the profile
was tuned with).  So every output names the installed engine and the BLAS kernels, every
command warns once when either differs from what the shipped detector profile was tuned
on (``provenance.engine`` and ``provenance.blas_core`` of
``detector/profiles/paddysim.json``), and importing paddysim asks OpenBLAS for the tuned
kernels (:func:`pin_blas_kernels`).  Versions come from the installed distributions'
metadata: nothing here imports MuJoCo.
"""

from __future__ import annotations

import ctypes
import functools
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

#: The distributions whose version is part of an output's provenance: the physics engine
#: and the numerical libraries under the simulator and the detector (numba only matters
#: with the ``fast`` extra; it is reported when installed).
ENGINE_DISTRIBUTIONS = ("mujoco", "numpy", "scipy", "numba")
#: The distribution whose version, when it differs from the profile's, is warned about
#: (measured to move the reference traces; numpy and scipy did not, docs/model.md).
TRACE_ENGINE = "mujoco"
#: The OpenBLAS kernel family the traces are tuned with (``OPENBLAS_CORETYPE``): the AVX2
#: kernels, which every x86-64 CPU since 2013 (Intel Haswell, AMD Zen) runs, and which
#: OpenBLAS picks by itself on AVX2 CPUs without AVX-512.
BLAS_CORETYPE = "Haswell"
#: numpy's AVX-512 dispatch targets as numpy 2.4 names them (the locked numpy); numpy
#: warns (ImportWarning) about a name that is not one of its build's dispatch targets.
NUMPY_AVX512_FEATURES = "X86_V4 AVX512_ICL AVX512_SPR"
#: The same before numpy 2.4 (numpy 2.2's wheels dispatch these).
_NUMPY_AVX512_FEATURES_BEFORE_2_4 = (
    "AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"
)
#: The numpy SIMD family the traces are tuned with (:func:`numpy_simd`).
NUMPY_SIMD = "AVX2"
#: CPU flags (``/proc/cpuinfo``) the :data:`BLAS_CORETYPE` kernels need.
_BLAS_CORE_FLAGS = frozenset({"avx2", "fma"})
#: The package's source root (``src/``'s parent in a checkout).
_SOURCE_ROOT = Path(__file__).resolve().parents[2]


#: The distributions a tuned profile records (``provenance.engine``): those under the
#: traces and the detector's numbers (numba's kernels are bit-identical to numpy's).
PROFILE_DISTRIBUTIONS = ("mujoco", "numpy", "scipy")


def installed_version(distribution: str) -> str | None:
    """The installed version of ``distribution`` (e.g. ``"4.1.0"``), or None if absent."""
    return _distribution_version(distribution)


@functools.cache
def _distribution_version(distribution: str) -> str | None:
    """:func:`installed_version`, looked up once per process.

    Fast path: the ``<name>-<version>.dist-info`` directory that installers write (the
    packaging specification's "Recording installed projects"), found on ``sys.path``
    with the name normalised as the specification does; importing
    :mod:`importlib.metadata` alone costs about 0.1 s of CPU, most of ``paddysim
    --version``.  Anything else (no such directory, several, an ``.egg-info``) asks
    :func:`importlib.metadata.version` (``tests/test_engine_lock.py`` checks both agree).
    """
    found, other = _dist_info_versions(distribution)
    if len(found) == 1 and not other:
        return found[0]
    if not found and not other:
        return None  # no metadata of it on sys.path: not installed
    from importlib import metadata

    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def _dist_info_versions(distribution: str) -> tuple[list[str], bool]:
    """The versions in the names of the ``.dist-info`` directories of ``distribution`` in
    the first ``sys.path`` entry that has any metadata of it (the entry
    ``importlib.metadata`` reads first), and whether that entry (or an earlier one, or a
    zip file on the path) has metadata of another form (``.egg-info``)."""
    want = _normalise(distribution)
    for entry in sys.path:
        if os.path.isfile(entry):  # a zip file on the path: leave it to importlib
            return [], True
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        found, other = [], False
        for name in names:
            stem, dot, suffix = name.rpartition(".")
            project, _dash, version = stem.partition("-")
            if not dot or suffix not in ("dist-info", "egg-info") or _normalise(project) != want:
                continue
            if suffix == "dist-info" and version:
                found.append(version)
            else:
                other = True
        if found or other:
            return found, other
    return [], False


def _normalise(name: str) -> str:
    """A project name as the packaging specification compares them."""
    return re.sub(r"[-_.]+", "_", name).lower()


def engine_versions() -> dict[str, str]:
    """The installed versions of :data:`ENGINE_DISTRIBUTIONS` (absent ones left out)."""
    versions = {name: installed_version(name) for name in ENGINE_DISTRIBUTIONS}
    return {name: v for name, v in versions.items() if v is not None}


def _cpu_flags() -> frozenset[str]:
    """The CPU's feature flags on Linux (``/proc/cpuinfo``); empty elsewhere."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("flags"):
                    return frozenset(line.partition(":")[2].split())
    except OSError:
        pass
    return frozenset()


def pin_cpu_kernels() -> list[str]:
    """Ask OpenBLAS for the :data:`BLAS_CORETYPE` kernels (``OPENBLAS_CORETYPE``) and numpy
    for its AVX2 loops (``NPY_DISABLE_CPU_FEATURES`` = :data:`NUMPY_AVX512_FEATURES`) when
    the CPU runs them and the variables are unset; returns the variables set here.

    Both libraries read their variable when numpy first loads, so this acts only before
    numpy is imported: ``paddysim`` calls it first thing.  On AVX-512 CPUs numpy's
    transcendental loops (``arctan2``, ``arcsin``, ...) take AVX-512 code whose last bits
    differ from its AVX2 and scalar code, so a batch and a sample-by-sample computation of
    the IMU's angles differed; with AVX2 everywhere both equal the tuned ones.  A value the
    user set is kept; on a CPU without AVX2/FMA (or not x86-64) nothing is set and the
    traces may differ from the documented ones (:func:`engine_mismatch` says so).
    """
    if "numpy" in sys.modules or platform.machine().lower() not in ("x86_64", "amd64"):
        return []
    if not _BLAS_CORE_FLAGS <= _cpu_flags():
        return []
    wanted = {"OPENBLAS_CORETYPE": BLAS_CORETYPE, "NPY_DISABLE_CPU_FEATURES": _avx512_names()}
    set_here = [name for name in wanted if name not in os.environ]
    for name in set_here:
        os.environ[name] = wanted[name]
    return set_here


def _avx512_names() -> str:
    """numpy's AVX-512 dispatch names for the installed numpy (read from its metadata, so
    that numpy is not imported)."""
    version = installed_version("numpy") or "0"
    try:
        major, minor = (int(p) for p in version.split(".")[:2])
    except ValueError:
        return NUMPY_AVX512_FEATURES
    return NUMPY_AVX512_FEATURES if (major, minor) >= (2, 4) else _NUMPY_AVX512_FEATURES_BEFORE_2_4


def numpy_simd() -> str:
    """``"AVX512"`` when numpy dispatches any AVX-512 loop in this process, else ``"AVX2"``
    (or ``"unknown"`` where numpy does not say)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # pragma: no cover - another numpy layout
        return "unknown"
    active = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    return "AVX512" if any(f.startswith("AVX512") or f == "X86_V4" for f in active) else "AVX2"


def blas_cores() -> dict[str, str]:
    """The OpenBLAS kernel family each loaded numpy / scipy OpenBLAS library runs (e.g.
    ``{"numpy": "Haswell", "scipy": "Haswell"}``); a library not found is left out."""
    out = {}
    for package in ("numpy", "scipy"):
        core = _openblas_core(package)
        if core is not None:
            out[package] = core
    return out


@functools.cache
def _openblas_core(package: str) -> str | None:
    """The core name of the OpenBLAS bundled with ``package`` (its ``.libs`` folder, as
    the PyPI wheels ship it), or None (another BLAS, or not found)."""
    try:
        module = __import__(package)
    except ImportError:
        return None
    libs = Path(module.__file__).resolve().parent.parent / f"{package}.libs"
    for lib in sorted(libs.glob("*openblas*")) if libs.is_dir() else []:
        try:
            handle = ctypes.CDLL(str(lib))
        except OSError:
            continue
        for symbol in (
            "scipy_openblas_get_corename64_",
            "scipy_openblas_get_corename",
            "openblas_get_corename64_",
            "openblas_get_corename",
        ):
            fn = getattr(handle, symbol, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                name = fn()
                return name.decode("ascii", "replace").strip() if name else None
    return None


def profile_engine() -> dict[str, str]:
    """The installed versions of :data:`PROFILE_DISTRIBUTIONS`, as a tuning run or a
    re-fingerprint records them in a profile's ``provenance.engine``."""
    versions = engine_versions()
    return {name: versions[name] for name in PROFILE_DISTRIBUTIONS if name in versions}


def profile_record() -> dict[str, object]:
    """What a tuning run or a re-fingerprint records of the engine in a profile's
    provenance: ``engine`` (:func:`profile_engine`), ``blas_core`` (numpy's OpenBLAS
    kernels, None when not found) and ``numpy_simd`` (:func:`numpy_simd`)."""
    return {
        "engine": profile_engine(),
        "blas_core": blas_cores().get("numpy"),
        "numpy_simd": numpy_simd(),
    }


@functools.cache
def git_commit() -> str | None:
    """The commit of the checkout paddysim runs from (``git describe --always --dirty``),
    or None when it is not run from a git checkout (an installed wheel)."""
    if not (_SOURCE_ROOT / ".git").exists():
        return None
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=_SOURCE_ROOT,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


@functools.cache
def tuned_blas_core() -> str | None:
    """The OpenBLAS kernel family the shipped profile's traces were made with
    (``provenance.blas_core``), or None where it is not recorded."""
    from detector.profile_provenance import builtin_provenance

    core = builtin_provenance("paddysim").get("blas_core")
    return str(core) if core is not None else None


@functools.cache
def tuned_engine() -> dict[str, str]:
    """The engine versions the shipped ``paddysim`` detector profile was tuned on
    (``provenance.engine``; {} for a profile that does not record them)."""
    from detector.profile_provenance import builtin_provenance

    engine = builtin_provenance("paddysim").get("engine", {})
    return {str(k): str(v) for k, v in engine.items()} if isinstance(engine, dict) else {}


def engine_mismatch() -> str | None:
    """One line saying that the installed MuJoCo (or the OpenBLAS kernels) differ from
    what the profile was tuned on, or None.

    Not an error: a user may compare engines on purpose; the traces and the tuned
    detector's scores then differ from the documented ones.
    """
    tuned = tuned_engine().get(TRACE_ENGINE)
    installed = installed_version(TRACE_ENGINE)
    if tuned is not None and installed != tuned:
        return (
            f"MuJoCo {installed or 'not installed'} differs from MuJoCo {tuned}, the engine "
            "the detector profile was tuned on: traces and scores will differ from the "
            "documented ones (install with the lock file, requirements/lock.txt)"
        )
    core = tuned_blas_core()
    running = blas_cores()
    other = {pkg: c for pkg, c in running.items() if core is not None and c != core}
    if other:
        names = ", ".join(f"{pkg}'s OpenBLAS runs {c}" for pkg, c in other.items())
        return (
            f"{names} kernels, the profile's traces were made with {core} kernels: traces "
            f"will differ in the last bits and outcomes may flip (set OPENBLAS_CORETYPE={core} "
            "or import paddysim before numpy)"
        )
    if numpy_simd() == "AVX512":
        return (
            "numpy runs its AVX-512 loops, the profile was made with its AVX2 loops: IMU "
            "angles and detector outputs differ in the last bits (import paddysim before "
            f'numpy, or set NPY_DISABLE_CPU_FEATURES="{_avx512_names()}")'
        )
    return None
