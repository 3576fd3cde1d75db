"""Longitudinal truck model ``eq:vehiclemodel2`` and energy ``eq:energy``.

    sdot = v,    vdot = u_hat - f1(phi(s)) - f2(v)

``f1(phi) = (m g/m_eff)(sin phi + gamma_r cos phi)`` (grade and rolling resistance),
``f2(v) = (k_air/m_eff) v^2`` (air drag), all per unit effective mass [m/s^2].
Energy per unit effective mass (``eq:energy`` with ``eq:drivetorque_from_accel``):
``w(t) = integral_0^t u_dr v dt'`` with ``u_dr = max(0, vdot + f1 + f2)``.

Float64 numpy throughout (simulation and evaluation, not a proof path); the parameters
are the exact :class:`~controllers.vehicle.VehicleParams` rounded once.
"""

from __future__ import annotations

import functools

import numpy as np

from .errors import ConfigError
from .range_policy import _arr
from .vehicle import VehicleParams

__all__ = ["f1", "f2", "truck_acceleration", "drive_input", "energy"]

_DEFAULT = VehicleParams()


@functools.lru_cache(maxsize=16)
def _coeffs(vehicle: VehicleParams) -> tuple[float, float, float]:
    """``(m g/m_eff [m/s^2], gamma_r [-], k_air/m_eff [1/m])``."""
    return (
        float(vehicle.mass * vehicle.gravity / vehicle.effective_mass),
        float(vehicle.rolling_resistance),
        float(vehicle.air_drag / vehicle.effective_mass),
    )


def f1(phi: np.ndarray, vehicle: VehicleParams | None = None) -> np.ndarray:
    """Grade and rolling resistance ``(m g/m_eff)(sin phi + gamma_r cos phi)`` [m/s^2].

    Parameters
    ----------
    phi : array_like
        Road slope [rad] (positive uphill).
    vehicle : VehicleParams, optional
        Truck parameters (default ``tab:truckparameters``).

    Returns
    -------
    numpy.ndarray
        float64, shape of ``phi``.
    """
    mg, gamma_r, _ = _coeffs(vehicle or _DEFAULT)
    phi = _arr(phi)
    return np.asarray(mg * (np.sin(phi) + gamma_r * np.cos(phi)), dtype=np.float64)


def f2(v: np.ndarray, vehicle: VehicleParams | None = None) -> np.ndarray:
    """Air drag ``(k_air/m_eff) v^2`` [m/s^2] at speed ``v`` [m/s] (no headwind).

    Parameters
    ----------
    v : array_like
        Truck speed [m/s].
    vehicle : VehicleParams, optional
        Truck parameters (default ``tab:truckparameters``).

    Returns
    -------
    numpy.ndarray
        float64, shape of ``v``.
    """
    _, _, k = _coeffs(vehicle or _DEFAULT)
    v = _arr(v)
    return np.asarray(k * v * v, dtype=np.float64)


def truck_acceleration(
    u_hat: np.ndarray, v: np.ndarray, phi: np.ndarray, vehicle: VehicleParams | None = None
) -> np.ndarray:
    """``vdot = u_hat - f1(phi) - f2(v)`` [m/s^2] (``eq:vehiclemodel2``).

    Parameters
    ----------
    u_hat : array_like
        Scaled net wheel torque ``T_w/(R m_eff)`` [m/s^2] (drive + brake).
    v : array_like
        Truck speed [m/s].
    phi : array_like
        Road slope [rad].
    vehicle : VehicleParams, optional
        Truck parameters (default ``tab:truckparameters``).

    Returns
    -------
    numpy.ndarray
        float64, broadcast shape.
    """
    return np.asarray(_arr(u_hat) - f1(phi, vehicle) - f2(v, vehicle), dtype=np.float64)


def drive_input(
    vdot: np.ndarray, v: np.ndarray, phi: np.ndarray, vehicle: VehicleParams | None = None
) -> np.ndarray:
    """Scaled driving torque ``u_dr = max(0, vdot + f1(phi) + f2(v))`` [m/s^2] (``eq:drivetorque_from_accel``).

    Parameters
    ----------
    vdot : array_like
        Truck acceleration [m/s^2].
    v : array_like
        Truck speed [m/s].
    phi : array_like
        Road slope [rad].
    vehicle : VehicleParams, optional
        Truck parameters (default ``tab:truckparameters``).

    Returns
    -------
    numpy.ndarray
        float64 ``>= 0``, broadcast shape (braking contributes nothing).
    """
    return np.asarray(
        np.maximum(0.0, _arr(vdot) + f1(phi, vehicle) + f2(v, vehicle)), dtype=np.float64
    )


def energy(
    t: np.ndarray,
    v: np.ndarray,
    vdot: np.ndarray,
    phi: np.ndarray,
    vehicle: VehicleParams | None = None,
) -> np.ndarray:
    """Cumulative drive energy per unit effective mass ``w(t)`` [J/kg] (``eq:energy``).

    ``w(t_k) = sum_{i<k} (t_{i+1} - t_i) (p_i + p_{i+1})/2`` with the drive power
    ``p = drive_input(vdot, v, phi) * v`` [W/kg] (trapezoid rule).

    Parameters
    ----------
    t : array_like
        Sample times [s], 1-D, non-decreasing.
    v : array_like
        Truck speed [m/s] at ``t``.
    vdot : array_like
        Truck acceleration [m/s^2] at ``t``.
    phi : array_like
        Road slope [rad] at ``t`` (or a scalar / broadcastable array).
    vehicle : VehicleParams, optional
        Truck parameters (default ``tab:truckparameters``).

    Returns
    -------
    numpy.ndarray
        ``w`` [J/kg] at every sample, float64, same length as ``t``, ``w[0] = 0``,
        non-decreasing.
    """
    t = _arr(t)
    if t.ndim != 1:
        raise ConfigError(f"energy: t has shape {t.shape}: must be a 1-D array of times [s]")
    try:
        p = np.broadcast_to(drive_input(vdot, v, phi, vehicle) * _arr(v), t.shape)
    except ValueError:
        raise ConfigError(
            f"energy: v, vdot and phi must have the length of t ({t.size}) or broadcast to it"
        ) from None
    dt = np.diff(t)
    if np.any(dt < 0):
        i = int(np.argmax(dt < 0))
        raise ConfigError(f"energy: t[{i}] = {t[i]} > t[{i + 1}] = {t[i + 1]}: t must be non-decreasing")
    out = np.zeros(t.shape, dtype=np.float64)
    if t.size > 1:
        out[1:] = np.cumsum(dt * (p[:-1] + p[1:]) / 2.0)
    return out
