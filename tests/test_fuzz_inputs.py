"""Fuzzing the readers of untrusted files: trial MCAPs (truncations, bit flips, zeroed
runs), profile JSON and budget TOML.  Every case either reads correctly (the same values
as the undamaged file) or raises the project's own error type; never anything else.

Deterministic (``derandomize=True``) and small, so the default run stays fast and CI
reproducible.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import _corrupt
from _trial_files import write_synthetic_trial
from detector.io import ReadError
from detector.io.mcap_reader import read_mcap
from detector.pipeline import METHODS, MODES
from detector.profiles import PROFILE_DIR, Profile, ProfileError, load_profile
from detector.spectral.wavelets import WAVELET_NAMES
from paddysim.evaluation.budget import BudgetError, load_budget, parse_budget
from paddysim.evaluation.limits import Budget
from paddysim.trial.mcap_file import read_ground_truth, read_trial_metadata

FUZZ = settings(
    max_examples=100,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
#: For the generated nested documents (slower to draw): fewer examples.
FUZZ_DOCS = settings(FUZZ, max_examples=30)
#: The fast tier's runs of the two slowest fuzz tests (each also runs in full as ``heavy``).
FUZZ_FAST = settings(FUZZ, max_examples=20)
FUZZ_DOCS_FAST = settings(FUZZ, max_examples=8)
NAMES = {"methods": METHODS, "modes": MODES, "wavelets": WAVELET_NAMES}
_counter = itertools.count()


# -- trial MCAPs ------------------------------------------------------------------------


@dataclass(frozen=True, repr=False)
class _Trial:
    """A synthetic trial file, its bytes and what the three readers read from it."""

    directory: Path
    data: bytes
    expected: tuple

    def __repr__(self) -> str:  # Hypothesis prints the arguments of a failing case
        return f"_Trial({self.directory / 'trial.mcap'}, {len(self.data)} bytes)"


@pytest.fixture(scope="module")
def trial(tmp_path_factory) -> _Trial:
    d = tmp_path_factory.mktemp("fuzz")
    path = d / "trial.mcap"
    write_synthetic_trial(path, np.random.default_rng(7), 8.0, 50.0)
    return _Trial(directory=d, data=path.read_bytes(), expected=_read_all(path))


def _read_all(path: Path) -> tuple:
    trace = read_mcap(path)
    gt = read_ground_truth(path)
    return (
        trace.t.tolist(),
        trace.accel.tolist(),
        trace.gyro.tolist(),
        None if trace.motor is None else trace.motor.tolist(),
        read_trial_metadata(path),
        {k: np.asarray(v).tolist() for k, v in gt.items()},
    )


def _damage() -> st.SearchStrategy:
    """(kind, position fraction, bit or width) of one damage to a file."""
    return st.tuples(
        st.sampled_from(["truncate", "flip", "zero", "flip-chunk", "zero-chunk"]),
        st.floats(0.0, 1.0, allow_nan=False),
        st.integers(0, 255),
    )


def _apply(data: bytes, kind: str, where: float, n: int) -> bytes:
    if kind == "truncate" or not data:
        return data[: int(where * len(data))]
    chunks = _corrupt.chunk_payloads(data) if kind.endswith("-chunk") else []
    if chunks:
        start, length = chunks[0]
        at = min(start + int(where * max(length - 1, 0)), len(data) - 1)
    else:  # anywhere (or no chunk left to aim at)
        at = min(int(where * len(data)), len(data) - 1)
    if kind.startswith("flip"):
        return _corrupt.flipped(data, at, bit=n % 8)
    width = 1 + n
    return data[:at] + bytes(len(data[at : at + width])) + data[at + width :]


_DAMAGE = st.lists(_damage(), min_size=1, max_size=3)


@pytest.mark.heavy
@FUZZ
@given(damage=_DAMAGE)
def test_damaged_trial_reads_correctly_or_raises_read_error(trial, damage) -> None:
    _damaged_trial_reads_correctly_or_raises_read_error(trial, damage)


@FUZZ_FAST
@given(damage=_DAMAGE)
def test_damaged_trial_reads_correctly_or_raises_read_error_fast(trial, damage) -> None:
    """The test above with fewer examples, for the fast tier."""
    _damaged_trial_reads_correctly_or_raises_read_error(trial, damage)


def _damaged_trial_reads_correctly_or_raises_read_error(trial, damage) -> None:
    directory, data, expected = trial.directory, trial.data, trial.expected
    for kind, where, n in damage:
        data = _apply(data, kind, where, n)
    path = directory / f"case{next(_counter)}.mcap"
    path.write_bytes(data)
    try:
        got = _read_all(path)
    except ReadError as exc:
        assert "\n" not in str(exc) and path.name in str(exc)
        return
    finally:
        path.unlink()
    assert got == expected  # read without complaint: then the values are the original's


def test_the_fuzzed_file_is_crc_protected(trial) -> None:
    """The premise of the test above: paddysim's writer stores the data section's CRC,
    so flips outside the chunks (schemas, metadata) are detectable."""
    from mcap.records import DataEnd
    from mcap.stream_reader import StreamReader

    directory, data = trial.directory, trial.data
    with (directory / "trial.mcap").open("rb") as f:
        ends = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, DataEnd)]
    assert len(ends) == 1 and ends[0].data_section_crc != 0
    bad = directory / "metadata_flip.mcap"
    bad.write_bytes(_corrupt.flipped_in_metadata(data))
    with pytest.raises(ReadError, match="crc validation failed in DataEnd"):
        read_trial_metadata(bad)


# -- profiles ---------------------------------------------------------------------------

_JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=8,
)


def _paths(obj, prefix=()):
    """Every (path, value) in a nested JSON object, depth first."""
    yield prefix, obj
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, (*prefix, i))


SHIPPED = json.loads((PROFILE_DIR / "paddysim.json").read_text())
SHIPPED_PATHS = [p for p, _ in _paths(SHIPPED) if p and p[0] != "provenance"]


def _set(obj, path, value, *, delete=False):
    obj = json.loads(json.dumps(obj))
    target = obj
    for key in path[:-1]:
        target = target[key]
    if delete and isinstance(target, dict):
        del target[path[-1]]
    elif delete:
        target.pop(path[-1])
    else:
        target[path[-1]] = value
    return obj


_EDITS = st.lists(
    st.tuples(st.sampled_from(SHIPPED_PATHS), _JSON, st.sampled_from(["set", "delete"])),
    min_size=1,
    max_size=3,
)
_EXTRA = st.none() | st.tuples(st.text(min_size=1, max_size=6), _JSON)


@pytest.mark.heavy
@FUZZ_DOCS
@given(edits=_EDITS, extra=_EXTRA)
def test_mutated_profile_loads_or_raises_profile_error(tmp_path, edits, extra) -> None:
    _mutated_profile_loads_or_raises_profile_error(tmp_path, edits, extra)


@FUZZ_DOCS_FAST
@given(edits=_EDITS, extra=_EXTRA)
def test_mutated_profile_loads_or_raises_profile_error_fast(tmp_path, edits, extra) -> None:
    """The test above with fewer examples, for the fast tier."""
    _mutated_profile_loads_or_raises_profile_error(tmp_path, edits, extra)


def _mutated_profile_loads_or_raises_profile_error(tmp_path, edits, extra) -> None:
    data = SHIPPED
    for path, value, op in edits:
        try:
            data = _set(data, path, value, delete=op == "delete")
        except (KeyError, IndexError, TypeError):  # an earlier edit removed the path
            continue
    if extra is not None and isinstance(data, dict):
        data = {**data, extra[0]: extra[1]}
    p = tmp_path / f"p{next(_counter)}.json"
    p.write_text(json.dumps(data))
    try:
        profile = load_profile(p)
    except ProfileError as exc:
        assert "\n" not in str(exc)
        return
    assert isinstance(profile, Profile)


@FUZZ
@given(raw=st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_arbitrary_bytes_as_profile_raise_profile_error(tmp_path, raw) -> None:
    p = tmp_path / f"p{next(_counter)}.json"
    p.write_bytes(raw)
    try:
        assert isinstance(load_profile(p), Profile)
    except ProfileError:
        pass


# -- budgets ----------------------------------------------------------------------------

_TOML = st.recursive(
    st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=8,
)
_KEYS = st.sampled_from(
    [
        *("paper", "cusum", "logistic", "window", "mydet:make", "heights", "50", "mode"),
        *("wavelet", "min_detection_rate", "max_latency_p95_s", "early_s", "late_s", "nope"),
    ]
)
_BUDGET = st.recursive(
    _TOML, lambda inner: st.dictionaries(_KEYS, inner, max_size=4), max_leaves=12
)


@FUZZ_DOCS
@given(data=st.dictionaries(_KEYS, _BUDGET, max_size=4))
def test_generated_budget_parses_or_raises_budget_error(data) -> None:
    try:
        budget = parse_budget(data, source="b.toml", **NAMES)
    except BudgetError as exc:
        assert "\n" not in str(exc)
        return
    assert isinstance(budget, Budget) and budget.methods


@FUZZ
@given(raw=st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_arbitrary_bytes_as_budget_raise_budget_error(tmp_path, raw) -> None:
    p = tmp_path / f"b{next(_counter)}.toml"
    p.write_bytes(raw)
    try:
        assert isinstance(load_budget(p, **NAMES), Budget)
    except BudgetError:
        pass
