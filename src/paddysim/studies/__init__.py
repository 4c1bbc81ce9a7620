"""The studies behind the shipped numbers: tuning the detector, training the risk models,
calibrating the ridge, deriving the CI budgets and the policy tables.

Each study is library code here; the scripts in ``experiments/`` are thin command-line
wrappers around it.  The layer sits above ``replicate`` and below ``commands``.
"""
