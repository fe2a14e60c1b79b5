"""Test-bench loads for the variator alone (a dynamometer on the secondary shaft).

A viscous brake ``T = c w`` gives the isolated variator steady states (the secondary speed
settles where ``i T_p = c w_s``), which a constant load torque does not.  The whole-vehicle
road load lives with the vehicle component.
"""

from __future__ import annotations

import math

from .. import signals
from ..model import Model


def viscous_load_model(coefficient: float, name: str = "viscous_load", *,
                       symbolic: bool = False) -> Model:
    """Viscous brake ``load_torque_out = c * load_speed``.

    Parameters
    ----------
    coefficient : float
        Damping coefficient ``c`` [N m s/rad], > 0.
    name : str
        Model name.
    symbolic : bool
        Make ``c`` the model parameter ``brake_coefficient`` (value ``coefficient``,
        allowed range [0, inf)), so it can vary without rebuilding.

    Returns
    -------
    Model
        Input ``load_speed`` [rad/s], output ``load_torque_out`` [N m]; connect them to the
        variator's ``secondary_speed`` and ``load_torque``.
    """
    if not coefficient > 0:
        raise ValueError(f"coefficient = {coefficient!r} N m s/rad is out of range: must be > 0")
    b = signals.model_builder(name)
    if symbolic:
        coefficient = b.parameter("brake_coefficient", coefficient, "N m s/rad",
                                  bounds=(0.0, math.inf), description="viscous brake c")
    speed = b.input("load_speed", "rad/s", nominal=300.0, description="brake shaft speed")
    b.output("load_torque_out", coefficient * speed, "N m", nominal=100.0,
             description="brake torque c w")
    return b.build()
