"""Optimal control by signal name: :class:`OCP` (problem, transcription) and :class:`MPCStep`
(the solver step built once, warm-started).  Part of the model core: no physics."""

from .problem import OCP, TRANSCRIPTIONS, Transcribed
from .solver import IPOPT_WARM_START, QP_SOLVERS, SOLVERS, MPCSolution, MPCStep

__all__ = ["IPOPT_WARM_START", "OCP", "QP_SOLVERS", "SOLVERS", "TRANSCRIPTIONS", "MPCSolution",
           "MPCStep", "Transcribed"]
