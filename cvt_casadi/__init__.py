"""cvt-casadi: physics-based, differentiable CVT powertrain models on CasADi."""

from .model import Event, Model, ModelBuilder, ModelError, Signal, compose
from .regime import OperatingRegime, operating_regime, ratio_family
from .results import SimResult, SimulationError
from .simulate import TimeSeries, simulate

__version__ = "0.1.0.dev0"

__all__ = [
    "Event",
    "Model",
    "ModelBuilder",
    "ModelError",
    "OperatingRegime",
    "Signal",
    "SimResult",
    "SimulationError",
    "TimeSeries",
    "compose",
    "operating_regime",
    "ratio_family",
    "simulate",
]
