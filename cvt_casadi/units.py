"""Unit conversion factors, each the SI value of one unit.

Multiply a value in the unit to get SI, divide an SI value to get the unit:
``w = 3000 * RPM`` [rad/s], ``n_rpm = w / RPM``; ``v = 50 * KMH`` [m/s], ``v_kmh = v / KMH``.
"""

from __future__ import annotations

import math

RPM = math.pi / 30.0  #: rad/s per rpm
KMH = 1.0 / 3.6  #: m/s per km/h
