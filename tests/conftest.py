"""Shared fixtures: the passenger-car variator and small reference models."""

from __future__ import annotations

import matplotlib
import pytest

matplotlib.use("Agg")

from cvt_casadi import ModelBuilder, compose, presets
from cvt_casadi.components.variator import variator_model


@pytest.fixture(scope="session")
def car_variator_params():
    return presets.passenger_car().variator


@pytest.fixture(scope="session")
def variator(car_variator_params):
    return variator_model(car_variator_params, initial_ratio=1.0, initial_speed=200.0)


def loaded_variator(variator_model_, coefficient: float, hold_ratio: bool):
    """Variator driving a viscous load; optionally the primary force holds the ratio."""
    connections = {"load_torque": "load_torque_out", "load_speed": "secondary_speed"}
    if hold_ratio:
        connections["primary_force"] = "equilibrium_primary_force"
    return compose("loaded_variator", [variator_model_, viscous_load_model(coefficient)],
                   connections)
