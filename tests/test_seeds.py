"""The seed registry: ranges of one kind never overlap, and the scripts use its ranges."""

from __future__ import annotations

import itertools

import pytest

from paddysim.seeds import REGISTRY, registry_markdown, seed_range


def test_ranges_of_one_kind_are_disjoint_and_well_formed() -> None:
    for r in REGISTRY:
        assert 0 <= r.first <= r.last, r
    for a, b in itertools.combinations(REGISTRY, 2):
        if a.kind == b.kind:
            assert a.last < b.first or b.last < a.first, (a.name, b.name)
    assert len({r.name for r in REGISTRY}) == len(REGISTRY)


def test_lookup_and_membership() -> None:
    ci = seed_range("ci_budget")
    assert 40_000 in ci and 40_100 not in ci and "40000" not in ci
    with pytest.raises(KeyError, match="known: training"):
        seed_range("nope")
    table = registry_markdown()
    assert all(f"| {r.name} | {r.first}-{r.last} |" in table for r in REGISTRY)


def test_blocks_lie_inside_a_range_and_never_overlap() -> None:
    from paddysim.seeds import BLOCK_PERTURBED_OFFSET, BLOCKS

    for b in BLOCKS:
        inside = [r for r in REGISTRY if r.kind == b.kind and b.first in r and b.last in r]
        assert inside, b.name
        twin = (b.first + BLOCK_PERTURBED_OFFSET, b.last + BLOCK_PERTURBED_OFFSET)
        assert all(s in inside[0] for s in twin), b.name
    spans = [(b.first + k, b.last + k) for b in BLOCKS for k in (0, BLOCK_PERTURBED_OFFSET)]
    for (a0, a1), (b0, b1) in itertools.combinations(spans, 2):
        assert a1 < b0 or b1 < a0, ((a0, a1), (b0, b1))
    assert seed_range("test_paper_levers").first == 31_500
