"""The whole tuning study, in order: identification, the filters' noise, the rules, the
baselines, the clock, the fast classifier, the held-out scores and their docs block; and
the paper rule's levers on their own test block."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from detector.profiles import Profile, profile_to_dict
from detector.spectral.wavelets import DEFAULT_WAVELET, WAVELET_NAMES
from paddysim.engine import profile_record
from paddysim.studies.tuning.baselines import tune_baselines, tune_clock
from paddysim.studies.tuning.held_out import LEVER_ROWS, held_out
from paddysim.studies.tuning.levers import tune_paper_levers
from paddysim.studies.tuning.logistic import tune_logistic
from paddysim.studies.tuning.noise import identify_model, tune_filter
from paddysim.studies.tuning.rule import tune_paper_filter, tune_rule
from paddysim.studies.tuning.scoring import FAILURES
from paddysim.studies.tuning.tables import (
    DOCS_END,
    levers_markdown,
    offline_timing_markdown,
    provenance,
    tables_markdown,
)
from paddysim.studies.tuning.trials import (
    IDENT_SPECS,
    TrialRecord,
    TrialSpec,
    lever_test_specs,
    plan_sets,
)
from paddysim.trial.provenance import trace_digest

#: Simulates (or loads) a named set of trials: ``run(name, specs)``.
RunTrials = Callable[[str, Sequence[TrialSpec]], list[TrialRecord]]


@dataclass(frozen=True, kw_only=True)
class TuningOutcome:
    """What a tuning run produced: the profile (with its provenance, no risk section) and
    the docs block (held-out tables and the paper rule's offline timing)."""

    profile: Profile
    block: str


def tune_profile(run: RunTrials, cache: Path, fingerprint: str, *, perturb: bool) -> TuningOutcome:
    """Identify and tune every method on the study's trial sets (``run`` simulates or loads
    them; ``cache`` holds the identification, keyed on ``fingerprint``), score them on the
    test set and render the docs block.  ``perturb``: half of each set on perturbed physics.
    """
    sets = plan_sets(perturb)
    fit = identify_model(run("identification", IDENT_SPECS), cache)
    print(
        "  identified: "
        + ", ".join(f"{k}={getattr(fit.params, k):.4g}" for k in fit.fitted)
        + f" (NIS {fit.nis_mean:.2f})"
    )
    train = run("training", sets["training"])
    profile = tune_filter(Profile(name="paddysim", model=fit.params, use_gyro=True), train)
    profile = replace(profile, decision={w: tune_rule(profile, train, w) for w in WAVELET_NAMES})
    profile = replace(
        profile, paper_filter=tune_paper_filter(train, run("validation", sets["validation"]))
    )
    profile = tune_baselines(profile, train)
    profile = tune_clock(profile, train)
    logistic, record = tune_logistic(profile, train, run("validation", sets["validation"]))
    profile = replace(profile, logistic=logistic)
    test = run("test", sets["test"])
    FAILURES.clear()
    results = held_out(profile, test)
    block = tables_markdown(results, test).replace(
        DOCS_END, offline_timing_markdown(profile, test) + "\n\n" + DOCS_END
    )
    prov = provenance(sets, fit, record, results, fingerprint)
    prov = {**prov, "trace_digest": trace_digest(), **profile_record()}
    return TuningOutcome(profile=replace(profile, provenance=prov), block=block)


def tune_levers(profile: Profile, run: RunTrials, *, perturb: bool) -> TuningOutcome:
    """The paper rule's two levers (:func:`tune_paper_levers`) tuned on the training trials,
    chosen on validation, scored once on the levers' fresh test block: ``profile`` with only
    its ``paper_filter`` section changed, and the levers' docs block."""
    before = profile_to_dict(profile)
    sets = plan_sets(perturb)
    train, val = run("training", sets["training"]), run("validation", sets["validation"])
    chosen, record = tune_paper_levers(profile.paper_filter, train, val)
    test = run("test (levers)", lever_test_specs())
    record["test_seeds"] = [min(s.seed for s in test), max(s.seed for s in test)]
    pf = profile.paper_filter.with_decision(DEFAULT_WAVELET, chosen)
    new = replace(profile, paper_filter=pf)
    FAILURES.clear()
    results = held_out(new, test, LEVER_ROWS)
    record["held_out"] = {k: v.to_dict() for k, v in results.items()}
    pf = replace(pf, provenance={**profile.paper_filter.provenance, "levers": record})
    new = replace(profile, paper_filter=pf)
    after: dict[str, Any] = profile_to_dict(new)
    changed = sorted(k for k in after if after[k] != before.get(k))
    assert set(changed) <= {"paper_filter", "decision"}, changed  # decision: new fields only
    return TuningOutcome(profile=new, block=levers_markdown(record, results, new, test))
