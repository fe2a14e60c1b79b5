"""Minimal-loss clamping maps over torque x ratio x primary speed (issue 12 item 1).

:func:`clamping_map` solves :class:`~controllers.optimal_clamping.SteadyClamping` on a grid
(one mapped ``nlpsol`` call) and keeps the forces and loss powers as arrays;
:meth:`ClampingMap.lookup` reads them through a CasADi linear interpolant (inputs clipped to
the grid, so nothing is extrapolated), usable in a symbolic closed loop;
:meth:`ClampingMap.plot` draws them against the safety-factor law.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import casadi as cs
import numpy as np

from cvt_casadi.presets import PassengerCar
from cvt_casadi.units import RPM

from .optimal_clamping import OptimalClampingSettings, SteadyClamping

#: arrays a map keeps, each of shape (torque, ratio, primary_speed)
MAP_FIELDS = ("primary_force", "secondary_force", "pump_power", "slip_loss", "torque_loss",
              "success")


def default_grid(params: PassengerCar, launch: str = "torque_converter", n_torque: int = 20,
                 n_ratio: int = 20, n_speed: int = 10) -> tuple[np.ndarray, ...]:
    """Grid covering the car's operation: torque from coasting (-0.5 T_max) to the launch
    device's peak (``T_max`` times the converter's stall ratio, or ``T_max`` with the clutch)
    [N m], the ratio range, primary speed 700 rpm ... the engine's maximum speed [rad/s].

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    n_torque, n_ratio, n_speed : int
        Grid points in torque, ratio and primary speed.
    """
    e = params.engine
    peak = e.max_torque * (params.torque_converter.stall_torque_ratio
                           if launch == "torque_converter" else 1.0)
    i_min, i_max = params.variator.ratio_limits
    return (np.linspace(-0.5 * e.max_torque, peak, n_torque),
            np.exp(np.linspace(np.log(i_min), np.log(i_max), n_ratio)),
            np.linspace(700 * RPM, e.max_speed, n_speed))


@dataclasses.dataclass
class ClampingMap:
    """Minimal-loss forces [N] and loss powers [W] on a torque x ratio x speed grid.

    ``success`` marks the points where every constraint holds (margin, thrust ratio,
    pressure range); elsewhere (torques the cylinders cannot hold with the margin) the forces
    are those at the maximum pressure the solver reached.

    Parameters
    ----------
    torque : numpy.ndarray
        Torque axis: torque the launch device puts on the primary [N m].
    ratio : numpy.ndarray
        Ratio axis [-].
    primary_speed : numpy.ndarray
        Primary-speed axis [rad/s].
    primary_force, secondary_force : numpy.ndarray
        Minimal-loss clamping forces on the grid [N].
    pump_power : numpy.ndarray
        Pump power at those forces [W].
    slip_loss : numpy.ndarray
        Belt slip power [W].
    torque_loss : numpy.ndarray
        Variator torque-loss power [W].
    success : numpy.ndarray
        Grid mask [-]: True where every constraint holds.
    settings : OptimalClampingSettings
        Margin of the map.
    launch : {"torque_converter", "dry_clutch"}
        Launch device the grid was made for.
    wall_time : float
        Wall-clock time of the map [s].
    params : PassengerCar, optional
        The car the map was computed for.
    """

    torque: np.ndarray
    ratio: np.ndarray
    primary_speed: np.ndarray
    primary_force: np.ndarray
    secondary_force: np.ndarray
    pump_power: np.ndarray
    slip_loss: np.ndarray
    torque_loss: np.ndarray
    success: np.ndarray
    settings: OptimalClampingSettings
    launch: str
    wall_time: float = 0.0
    #: the car the map was solved for (not saved: :meth:`load` takes the preset's)
    params: PassengerCar | None = None

    @property
    def grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.torque, self.ratio, self.primary_speed

    @property
    def loss_power(self) -> np.ndarray:
        """Pump + slip + torque-loss power [W]."""
        return self.pump_power + self.slip_loss + self.torque_loss

    @functools.cached_property
    def _interpolants(self) -> dict[str, cs.Function]:
        grid = [list(g) for g in self.grid]
        return {name: cs.interpolant(f"optimal_{name}", "linear", grid,
                                     getattr(self, name).ravel(order="F"))
                for name in MAP_FIELDS if name != "success"}

    def lookup(self, name: str, torque: Any, ratio: Any, primary_speed: Any) -> Any:
        """``name`` (a field of :data:`MAP_FIELDS` but ``success``) at a condition, linear
        between the grid points; the inputs are clipped to the grid (numbers or CasADi
        expressions)."""
        if name not in self._interpolants:
            raise ValueError(f"name = {name!r} is not allowed: must be one of "
                             f"{sorted(self._interpolants)}")
        args = [cs.fmin(cs.fmax(x, float(g[0])), float(g[-1]))
                for x, g in zip((torque, ratio, primary_speed), self.grid, strict=True)]
        out = self._interpolants[name](cs.vertcat(*args))
        return float(out) if isinstance(out, cs.DM) else out

    def save(self, path: Any) -> None:
        """Write the map as ``.npz`` (grids, fields, margin, launch)."""
        np.savez(path, torque=self.torque, ratio=self.ratio, primary_speed=self.primary_speed,
                 **{n: getattr(self, n) for n in MAP_FIELDS}, margin=self.settings.margin,
                 margin_kind=self.settings.margin_kind, launch=self.launch)

    @classmethod
    def load(cls, path: Any) -> ClampingMap:
        """Read a map written by :meth:`save`."""
        with np.load(path) as data:
            settings = OptimalClampingSettings(margin=float(data["margin"]),
                                               margin_kind=str(data["margin_kind"]))
            return cls(data["torque"], data["ratio"], data["primary_speed"],
                       *(data[n] for n in MAP_FIELDS), settings=settings,
                       launch=str(data["launch"]))

    def plot(self, problem: SteadyClamping | None = None, speed_index: int | None = None
             ) -> Any:
        """Contours over torque x ratio at one primary speed: the optimal secondary force,
        its ratio to the safety-factor law's, and the loss power saved [W]."""
        import matplotlib.pyplot as plt

        if problem is None:
            from cvt_casadi import presets

            problem = SteadyClamping(self.params or presets.passenger_car(), self.launch,
                                     self.settings)
        k = len(self.primary_speed) // 2 if speed_index is None else speed_index
        w = self.primary_speed[k]
        tt, ii = np.meshgrid(self.torque, self.ratio, indexing="ij")
        sf = problem.safety_factor_forces(tt.ravel(), ii.ravel(), w)
        sf_terms = problem.terms_at(sf, tt.ravel(), ii.ravel(), w)
        sf_loss = (sf_terms["pump_power"] + sf_terms["slip_loss"]
                   + sf_terms["torque_loss"]).reshape(tt.shape)
        fig, axes = plt.subplots(1, 3, figsize=(14, 4), sharey=True)
        panels = (("optimal secondary force [kN]", self.secondary_force[:, :, k] / 1e3),
                  ("optimal / safety-factor secondary force [-]",
                   self.secondary_force[:, :, k] / sf[1].reshape(tt.shape)),
                  ("loss power saved vs safety factor [W]",
                   sf_loss - self.loss_power[:, :, k]))
        for ax, (title, z) in zip(axes, panels, strict=True):
            cf = ax.contourf(tt, ii, z, levels=14)
            fig.colorbar(cf, ax=ax)
            ax.contour(tt, ii, self.success[:, :, k].astype(float), levels=[0.5],
                       colors="k", linewidths=0.8)
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("torque on the primary [N m]")
        axes[0].set_ylabel("ratio [-]")
        fig.suptitle(f"minimal-loss clamping, {self.launch}, {w / RPM:.0f} rpm, margin "
                     f"{self.settings.margin:g} ({self.settings.margin_kind})")
        fig.tight_layout()
        return fig


def clamping_map(params: PassengerCar, launch: str = "torque_converter",
                 settings: OptimalClampingSettings | None = None,
                 grid: tuple[Any, Any, Any] | None = None) -> ClampingMap:
    """Solve the minimal-loss clamping on a grid (default :func:`default_grid`).

    Parameters
    ----------
    params : PassengerCar
        The car.
    launch : {"torque_converter", "dry_clutch"}
        Launch device.
    settings : OptimalClampingSettings, optional
        Margin.
    grid : (torque [N m], ratio [-], primary_speed [rad/s]), optional
        Increasing 1-D grids.
    """
    torque, ratio, speed = (np.asarray(g, float) for g in (grid or default_grid(params, launch)))
    for name, g in (("torque", torque), ("ratio", ratio), ("primary_speed", speed)):
        if g.ndim != 1 or g.size < 2 or np.any(np.diff(g) <= 0):
            raise ValueError(f"grid {name} = {g!r} is not allowed: must be 1-D, strictly "
                             "increasing, with at least 2 points")
    problem = SteadyClamping(params, launch, settings)
    tt, ii, ww = np.meshgrid(torque, ratio, speed, indexing="ij")
    sol = problem.solve_grid(tt.ravel(), ii.ravel(), ww.ravel())
    shape = tt.shape
    cmap = ClampingMap(torque, ratio, speed, sol.primary_force.reshape(shape),
                       sol.secondary_force.reshape(shape),
                       sol.terms["pump_power"].reshape(shape),
                       sol.terms["slip_loss"].reshape(shape),
                       sol.terms["torque_loss"].reshape(shape), sol.success.reshape(shape),
                       problem.settings, launch, sol.wall_time, params)
    return cmap


@functools.lru_cache(maxsize=8)
def cached_clamping_map(params: PassengerCar, launch: str,
                        settings: OptimalClampingSettings) -> ClampingMap:
    """:func:`clamping_map` on the default grid, computed once per car, launch and margin.

    Parameters
    ----------
    params : PassengerCar
        The car's parameter sets (e.g. :func:`cvt_casadi.presets.passenger_car`).
    launch : {"torque_converter", "dry_clutch"}
        Launch device between engine and variator.
    settings : OptimalClampingSettings
        Margin of the map.
    """
    return clamping_map(params, launch, settings)
