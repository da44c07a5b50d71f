"""Case studies: one module each, with a ``run(...)`` function that returns a :class:`StudyResult`
(figures, named claims, table, plot paths) and writes plots.

``STUDIES`` maps the name used by ``jaxctl reproduce NAME`` to ``(summary, "module:function")``; the
module is imported only when the study runs.
"""

from ._result import Claim, StudyResult

__all__ = ["STUDIES", "Claim", "StudyResult"]

STUDIES: dict[str, tuple[str, str]] = {
    "mrmrac": (
        "MR-MRAC vs MRAC/R-MRAC on the plasma spray process (seed 000 ch. 1, Figs. 4-6)",
        "jaxctl.studies.mrmrac:run",
    ),
    "pso-lqr": (
        "LQR weights of the inverted pendulum tuned by PSO, gradient and both (seed 001 Sec. 2.1, Fig. 8)",
        "jaxctl.studies.pso_lqr:run",
    ),
    "gas-sweetening": (
        "Gas-sweetening absorber: MPC vs decoupled PI, IAE per output (seed 000 ch. 7, Table 2)",
        "jaxctl.studies.gas_sweetening:run",
    ),
    "teg": (
        "Conflicting timed event graphs: (min,+) control laws for capacity and time constraints "
        "(seed 000 ch. 5, Theorems 1-6)",
        "jaxctl.studies.teg:run",
    ),
    "pose": (
        "Stereo 3D walking pose: low-rank filters + puppet models (seed 000 ch. 3, Fig. 17)",
        "jaxctl.studies.pose:run",
    ),
}
