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


def test_blocks_lie_inside_one_range_and_do_not_overlap() -> None:
    from paddysim.seeds import BLOCKS, blocks_markdown

    for b in BLOCKS:
        assert b.first <= b.last
        parents = [r for r in REGISTRY if r.kind == b.kind and b.first in r and b.last in r]
        assert len(parents) == 1, b.name
        assert seed_range(b.name) == b
    for a, b in itertools.combinations(BLOCKS, 2):
        if a.kind == b.kind:
            assert a.last < b.first or b.last < a.first, (a.name, b.name)
    assert all(f"| {b.name} | {b.first}-{b.last} |" in blocks_markdown() for b in BLOCKS)
    # the wheel round's test block: 100 nominal, 100 perturbed seeds, 5000 apart
    nominal, perturbed = (
        seed_range("risk_wheels_test_nominal"),
        seed_range("risk_wheels_test_perturbed"),
    )
    assert perturbed.first - nominal.first == 5000 and nominal.last - nominal.first == 99
    # the paper levers' test block (issue 20): 60 nominal, 60 perturbed seeds, 5000 apart
    nominal, perturbed = (
        seed_range("paper_levers_test_nominal"),
        seed_range("paper_levers_test_perturbed"),
    )
    assert perturbed.first - nominal.first == 5000 and nominal.last - nominal.first == 59
    assert perturbed.last - perturbed.first == 59
