"""The detector tests' synthetic traces, each made once per session.

:func:`collision_trace` is :func:`detector.estimation.synthetic.collision_trace` with a
memory: a second call with a generator in the same state and the same arguments gets the
first call's result and leaves the generator where the first call left it, so a test sees
exactly what a fresh call would give (the generator's next draws included).  Many tests
read the same few traces (the clear collisions of seed 42, the paper rule's held-out
seeds), and each costs a per-sample loop; here it is paid once.

The shared arrays are read-only: a test that writes into one fails at that line instead
of changing the trace another test reads (copy it first).  Each call returns its own
:class:`SyntheticTrace` and :class:`ImuTrace` objects with their own ``meta`` dict.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any

import numpy as np

from detector.estimation import synthetic
from detector.estimation.synthetic import SyntheticTrace

#: (generator type and state before the call, keyword arguments) -> (result, state after).
_MADE: dict[tuple[str, str], tuple[SyntheticTrace, dict[str, Any]]] = {}


def _read_only(trace: SyntheticTrace) -> SyntheticTrace:
    for field in fields(trace.trace):
        value = getattr(trace.trace, field.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    trace.z.flags.writeable = False
    return trace


def collision_trace(rng: np.random.Generator, **kwargs: Any) -> SyntheticTrace:
    """:func:`detector.estimation.synthetic.collision_trace` (``rng``, ``kwargs``), made
    once per generator state and arguments; the generator ends in the state a fresh call
    leaves it in."""
    key = (repr(rng.bit_generator.state), repr(sorted(kwargs.items())))
    if key not in _MADE:
        made = _read_only(synthetic.collision_trace(rng, **kwargs))
        _MADE[key] = (made, rng.bit_generator.state)
    made, after = _MADE[key]
    rng.bit_generator.state = after
    trace = replace(made.trace, meta=dict(made.trace.meta))
    return replace(made, trace=trace)
