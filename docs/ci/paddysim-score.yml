# Example GitHub Actions workflow: score the detector on a cached simulated sweep against
# the project's budget and against the main branch's last score, and upload the reports.
# Copy it to .github/workflows/ (tests/test_ci_workflow.py runs its `run:` steps locally,
# on a tiny sweep, without the install step).
name: detection score

on:
  push:
    branches: [main]
  pull_request:

env:
  # the CI budget sweep (paddysim.evaluation.budget.ci_sweep_spec): 16 trials
  SWEEP_ARGS: --heights 0,40,50,60 --trials 4 --seed 40000 --run-up 100,800
  SWEEP_DIR: ci-sweep
  BUDGET: experiments/budget.toml
  REPORTS: reports

jobs:
  score:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"
      - name: Install
        run: python -m pip install -c requirements/lock.txt -e '.[test]'
      - name: Cache key of the sweep
        id: sweep-key
        run: echo "key=$(python -m paddysim sweep --cache-key $SWEEP_ARGS)" >> "$GITHUB_OUTPUT"
      - name: Restore the sweep
        uses: actions/cache@v4
        with:
          path: ${{ env.SWEEP_DIR }}
          key: ${{ steps.sweep-key.outputs.key }}
      - name: Simulate the trials the cache lacks
        run: python -m paddysim sweep --out "$SWEEP_DIR" $SWEEP_ARGS --workers 2 --no-progress
      - name: Restore the main branch's score
        uses: actions/cache/restore@v4
        with:
          path: baseline.json
          key: paddysim-score-main-${{ steps.sweep-key.outputs.key }}-${{ github.sha }}
          restore-keys: paddysim-score-main-${{ steps.sweep-key.outputs.key }}-
      - name: Score against the budget and the baseline
        run: |
          mkdir -p "$REPORTS"
          args=("$SWEEP_DIR" --budget "$BUDGET" --workers 2 --json
                --junit-xml "$REPORTS/score.xml" --summary-md "$REPORTS/summary.md")
          if [ -f baseline.json ]; then args+=(--baseline baseline.json); fi
          set +e
          python -m paddysim score "${args[@]}" > "$REPORTS/score.json"
          status=$?
          set -e
          cat "$REPORTS/summary.md" >> "$GITHUB_STEP_SUMMARY"
          exit $status
      - name: Upload the reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: paddysim-score
          path: ${{ env.REPORTS }}
      - name: Keep this score as the baseline of later runs
        if: github.ref == 'refs/heads/main'
        run: cp "$REPORTS/score.json" baseline.json
      - name: Save the baseline
        if: github.ref == 'refs/heads/main'
        uses: actions/cache/save@v4
        with:
          path: baseline.json
          key: paddysim-score-main-${{ steps.sweep-key.outputs.key }}-${{ github.sha }}
