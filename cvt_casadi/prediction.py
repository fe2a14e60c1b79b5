"""Reduced prediction models for ratio and clamping control (NMPC, clamping optimisation).

:func:`ratio_prediction_model` is a sub-assembly of the Powertrain's own components: the
hydraulics (:func:`~cvt_casadi.components.hydraulics.add_hydraulics`), the final drive
(:func:`~cvt_casadi.components.driveline.add_final_drive`) and the variator with quasi-static
slip (:func:`~cvt_casadi.components.variator.add_quasi_static_variator`): the belt's slip mode
(eigenvalues -9e3 ... -2.5e4 1/s) is replaced by its steady state, so the model is not stiff and
an explicit multiple-shooting step of 10-20 ms needs a handful of RK4 sub-steps instead of ~90.

What the reduction assumes (each is an exogenous input an NMPC previews or holds):

* the wheel speed is imposed (``wheel_speed`` and ``wheel_acceleration`` inputs: a dynamometer,
  or the vehicle, whose speed the ratio hardly moves within a horizon of a second);
* the launch device delivers the torque ``input_torque`` to the primary shaft (engine torque
  times the converter's multiplication, 1 when locked); the pump is driven at ``engine_speed``;
* the inertia turning with the primary, ``upstream_inertia`` [kg m^2] (a model parameter:
  pulley + turbine + engine and impeller when locked, or pulley + disc + engine with the clutch
  engaged), takes the torque ``J_up dw_p/dt`` of every shift.
"""

from __future__ import annotations

from typing import Any

from . import signals
from .components import driveline, hydraulics
from .components import variator as var
from .model import Model
from .presets import PassengerCar

#: parameter sets of the car the prediction model uses
PREDICTION_PARAMETER_SETS = ("variator", "hydraulics", "driveline", "driveline_loss")


def upstream_inertia(params: PassengerCar, launch: str = "torque_converter",
                     engaged: Any = 1.0) -> Any:
    """Inertia turning with the primary shaft [kg m^2]: primary pulley + turbine, plus
    ``engaged`` (0 open ... 1 locked; a number or an expression) times impeller + engine; with
    the dry clutch pulley + ``engaged`` times (engine + disc).

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets.
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    engaged : float or casadi expression
        Engagement of the launch device [-]: 0 open, 1 locked.
    """
    c = params
    if launch == "torque_converter":
        base = c.variator.primary_inertia + c.torque_converter.turbine_inertia
        coupled = c.engine.inertia + c.torque_converter.impeller_inertia
    elif launch == "dry_clutch":
        base, coupled = c.variator.primary_inertia, c.engine.inertia + c.clutch.disc_inertia
    else:
        raise ValueError(f"launch = {launch!r} is not allowed: must be 'torque_converter' or "
                         "'dry_clutch'")
    return base + engaged * coupled


def ratio_prediction_model(params: PassengerCar, *, launch: str = "torque_converter",
                           initial_ratio: float = 1.0, initial_wheel_speed: float = 40.0,
                           symbolic: tuple[str, ...] = (), shift_rate_lag: float = 0.02,
                           name: str = "ratio_prediction") -> Model:
    """Variator (quasi-static slip) + hydraulics + final drive with the wheel speed imposed.

    Parameters
    ----------
    params : PassengerCar
        The car's parameters (the same sets the Powertrain is built from).
    launch : {"torque_converter", "dry_clutch"}
        Sets the default ``upstream_inertia`` (engaged).
    initial_ratio : float
        Start value of ``ratio`` [-].
    initial_wheel_speed : float
        Default of the ``wheel_speed`` input [rad/s].
    symbolic : tuple of str
        ``"<set>.<field>"`` of the sets in :data:`PREDICTION_PARAMETER_SETS` that become
        model parameters (e.g. ``"variator.friction_coefficient"``).
    shift_rate_lag : float
        Time constant [s] of the state ``inertia_shift_rate`` (a model parameter): the inertia
        torque follows the shift rate with this lag, the regularisation of an implicit loop
        (:func:`~cvt_casadi.components.variator.quasi_static_belt_torque`).
    name : str
        Model name.

    Returns
    -------
    Model
        States ``ratio``, ``primary_pressure``, ``secondary_pressure``,
        ``inertia_shift_rate``; inputs
        ``wheel_speed``, ``wheel_acceleration``, ``engine_speed`` [rad/s, rad/s^2],
        ``input_torque`` [N m], ``primary_pressure_command``, ``secondary_pressure_command``
        [Pa]; parameters ``upstream_inertia`` [kg m^2], ``shift_rate_lag`` [s] and the
        symbolic fields; outputs of the
        hydraulics, the final drive and the variator (``primary_speed``, the torque ratios and
        capacities at both pulleys, ``traction_usage``, ``shift_rate``, ``pump_power``,
        ``variator_torque_loss``, ...).
    """
    from .powertrain import split_symbolic

    fields = split_symbolic(tuple(symbolic), PREDICTION_PARAMETER_SETS)
    asm = signals.assembly(name)
    p = {n: asm.parameters(getattr(params, n), fields[n], prefix=f"{n}.")
         for n in PREDICTION_PARAMETER_SETS}
    asm.driven_shaft("wheel_speed", default=initial_wheel_speed)
    driveline.add_final_drive(asm, p["driveline"], p["driveline_loss"])  # secondary -> wheel
    ratio = var.add_ratio_state(asm, p["variator"], initial_ratio)
    asm.gear("primary_speed", to="secondary_speed", ratio=ratio)  # no slip
    w_primary0 = initial_ratio * initial_wheel_speed * params.driveline.final_drive_ratio
    asm.driven_shaft("engine_speed", default=max(w_primary0, params.engine.idle_speed))
    hydraulics.add_hydraulics(asm, p["hydraulics"], initial_pressures=(1e6, 1e6),
                              default_command=1e6)
    t_in = asm.input("input_torque", default=50.0)
    a_wheel = asm.input("wheel_acceleration", default=0.0)
    j_up = asm.builder.parameter("upstream_inertia", upstream_inertia(params, launch),
                                 "kg m^2", bounds=(0.0, 10.0),
                                 description="inertia turning with the primary shaft")
    lag = asm.builder.parameter("shift_rate_lag", shift_rate_lag, "s", bounds=(1e-3, 1.0),
                                description="lag of the shift rate the inertia torque follows")
    var.add_quasi_static_variator(asm, p["variator"], input_torque=t_in, upstream_inertia=j_up,
                                  secondary_acceleration=p["driveline"].final_drive_ratio
                                  * a_wheel, shift_rate_lag=lag)
    return asm.build()
