"""The detector's tuning study (``experiments/tune_detector.py`` is its command line).

Modules by job: :mod:`.trials` (the training, validation and test sets and the cached
trials), :mod:`.scoring` (scores and objectives), :mod:`.noise` (identification and the
filters' noise), :mod:`.rule` (the paper's rule and filter), :mod:`.levers` (the rule's
guard and per-event thresholds), :mod:`.baselines` (thresholds and the clock),
:mod:`.logistic` (the fast classifier), :mod:`.held_out` (scores on the test trials),
:mod:`.tables` (the generated docs blocks and the provenance record) and :mod:`.figure`.
"""
