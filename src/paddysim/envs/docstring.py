"""The ridge-crossing env's class docstring, assembled from the sections written beside
the code each describes (the task, the observation, the arguments, the rendering)."""

from __future__ import annotations

from paddysim.envs.observation import OBSERVATION_DOC
from paddysim.envs.params import arguments_doc
from paddysim.envs.rendering import RENDERING_DOC
from paddysim.envs.task import TASK_DESCRIPTION, TASK_DOC


def _indent(text: str, prefix: str) -> str:
    return "\n".join(prefix + line if line else line for line in text.splitlines())


def class_doc(template: str) -> str:
    """``template`` with each section's placeholder (``    TASK_DESCRIPTION``,
    ``    OBSERVATION_DOC``, ``    TASK_DOC``, ``    ARGUMENTS_DOC``, ``    RENDERING_DOC``)
    replaced by that section, indented by four spaces."""
    sections = {
        "TASK_DESCRIPTION": TASK_DESCRIPTION,
        "OBSERVATION_DOC": OBSERVATION_DOC,
        "TASK_DOC": TASK_DOC,
        "ARGUMENTS_DOC": arguments_doc(),
        "RENDERING_DOC": RENDERING_DOC,
    }
    for name, text in sections.items():
        template = template.replace("    " + name, _indent(text, "    "))
    return template
