"""Derive experiments/budget.toml from held-out scores by the documented margin rule.

The limits of the project's detection budget come from a held-out sweep (sweep seeds
``budget_held_out`` of the seed registry), never from the CI sweep they are applied to
(``ci_budget``).  Score the held-out sweep once per mode, then derive:

    paddysim sweep --out heldout --heights 0,40,50,60 --trials 8 --seed 30202 --workers 2
    paddysim score heldout --method paper,paper-gyro,clock --json > offline.json
    paddysim score heldout --method logistic,cusum,clock --mode online --json > online.json
    python experiments/derive_budget.py offline.json online.json --out experiments/budget.toml

Margin rule, the same for every method (n contact trials and N trials of the CI sweep,
M its minutes of motor-on time, computed from its plan without simulating it):

* ``min_detection_rate``: the largest k/n with P(X < k) <= 5 % for X ~ Binomial(n, p), p
  the held-out rate (a held-out n/n or 0/n is taken as 1 - 3/n or 3/n, the rule of three);
* ``max_false_alarms_per_trial`` / ``_per_min``: the smallest count m with P(X > m) <= 5 %
  for X ~ Poisson(N f), f the held-out false alarms per trial (3 / held-out trials when
  none was seen), as m / N and m / M;
* timing limits: the held-out value + 0.25 s (a third of a lobe period), rounded up to
  0.05 s; a metric without held-out data gets no limit.  Offline decisions are made at the
  trace's end, so offline latency is not budgeted.

The clock (``clock``) gets no table: it is the negative control, which the CI test runs
against the budget of the default online method and requires to fail.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from detector.fileio import atomic_path
from paddysim.evaluation.budget import ci_sweep_spec
from paddysim.studies.budget import budget_toml, header


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scores", nargs="+", type=Path, help="paddysim score --json outputs")
    ap.add_argument("--out", type=Path, required=True, help="budget TOML to write")
    ap.add_argument("--heldout", default="", help="how the held-out sweep was made (header)")
    args = ap.parse_args(argv)
    scores: list[dict[str, Any]] = []
    window: dict[str, float] = {}
    for path in args.scores:
        record = json.loads(path.read_text(encoding="utf-8"))
        scores += record["methods"]
        window = record["window"]
    text = budget_toml(scores, ci_sweep_spec(), header(args.heldout, scores), window)
    with atomic_path(args.out) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
