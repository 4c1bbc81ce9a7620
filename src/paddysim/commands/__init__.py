"""Subcommands of the ``paddysim`` CLI (one module each)."""
