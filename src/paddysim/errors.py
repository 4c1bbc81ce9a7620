"""Error types that the CLI turns into one-line messages."""


class UsageError(Exception):
    """Bad input or usage: the CLI prints ``paddysim: error: <message>`` and exits 2."""


class SimulationDiverged(RuntimeError):
    """The physics became non-finite or MuJoCo raised a warning that invalidates the trial."""
