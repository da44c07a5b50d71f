"""Case studies: one module each, with a ``run(...)`` function that returns figures and writes plots.

``STUDIES`` maps the name used by ``jaxctl reproduce NAME`` to ``(summary, "module:function")``; the
module is imported only when the study runs.
"""

STUDIES: dict[str, tuple[str, str]] = {}
