"""A catamaran plant beyond the kinematic model of eq. (22), integrated at 100 Hz.

States (ENU, SI): east, north, yaw, yaw rate r, rudder angle delta, water speed V.

    d delta/dt = sat(u, rate limit), delta clipped at the angle limit
    dr/dt      = ((V / L) delta - r) / tau_yaw          (yaw lags the rudder: the 4th state)
    d yaw/dt   = r
    dV/dt      = (V_cruise - V) / tau_speed
    d east/dt  = V cos(yaw) + current_east,  d north/dt = V sin(yaw) + current_north

Sensors: a differential GPS whose position error is a Gauss-Markov process
(sigma about 0.36 m, correlation time tens of seconds) plus a few centimetres
of white noise; GPS velocity with white noise; rudder angle with noise. Every
random source draws from one seeded generator, so a run is repeatable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["PlantParameters", "PlantState", "SensorReadings", "CatamaranPlant"]


@dataclass(frozen=True)
class PlantParameters:
    lever_m: float = 3.62
    yaw_lag_s: float = 0.6
    speed_lag_s: float = 5.0
    cruise_speed_mps: float = 2.0
    rudder_rate_limit_rad_s: float = math.radians(25.0)
    rudder_angle_limit_rad: float = math.radians(25.0)
    current_east_mps: float = 0.0
    current_north_mps: float = 0.0
    gps_slow_error_std_m: float = 0.36
    gps_slow_error_correlation_s: float = 30.0
    gps_fast_noise_std_m: float = 0.02
    gps_velocity_noise_std_mps: float = 0.03
    rudder_angle_noise_std_rad: float = math.radians(0.2)
    step_s: float = 0.01
    seed: int = 0


@dataclass(frozen=True)
class PlantState:
    east_m: float = 0.0
    north_m: float = 0.0
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    rudder_angle_rad: float = 0.0
    water_speed_mps: float = 2.0
    rudder_rate_rad_s: float = 0.0
    time_s: float = 0.0

    @property
    def velocity_enu_mps(self) -> tuple[float, float]:
        return self.water_speed_mps * math.cos(self.yaw_rad), self.water_speed_mps * math.sin(self.yaw_rad)


@dataclass(frozen=True)
class SensorReadings:
    """What the boat's sensors report at one instant (SI, ENU)."""

    gps_east_m: float
    gps_north_m: float
    gps_velocity_east_mps: float
    gps_velocity_north_mps: float
    rudder_angle_rad: float
    heading_rad: float
    water_speed_mps: float


class CatamaranPlant:
    """The boat: `step(u)` advances one integration step (100 Hz by default)."""

    def __init__(self, params: PlantParameters = PlantParameters(), state: PlantState | None = None) -> None:
        self.params = params
        self.state = state or PlantState(water_speed_mps=params.cruise_speed_mps)
        self.rng = np.random.default_rng(params.seed)
        self.gps_error_m = self.rng.standard_normal(2) * params.gps_slow_error_std_m

    def step(self, rudder_rate_command_rad_s: float) -> PlantState:
        p, s = self.params, self.state
        dt = p.step_s
        u = rudder_rate_command_rad_s if math.isfinite(rudder_rate_command_rad_s) else 0.0
        rate = max(-p.rudder_rate_limit_rad_s, min(p.rudder_rate_limit_rad_s, u))
        delta = s.rudder_angle_rad + rate * dt
        if abs(delta) > p.rudder_angle_limit_rad:
            delta = math.copysign(p.rudder_angle_limit_rad, delta)
            rate = (delta - s.rudder_angle_rad) / dt
        v = s.water_speed_mps + (p.cruise_speed_mps - s.water_speed_mps) / p.speed_lag_s * dt
        r = s.yaw_rate_rad_s + ((v / p.lever_m) * delta - s.yaw_rate_rad_s) / p.yaw_lag_s * dt
        yaw = s.yaw_rad + r * dt
        east = s.east_m + (v * math.cos(yaw) + p.current_east_mps) * dt
        north = s.north_m + (v * math.sin(yaw) + p.current_north_mps) * dt
        phi = math.exp(-dt / p.gps_slow_error_correlation_s)
        self.gps_error_m = phi * self.gps_error_m + math.sqrt(1 - phi**2) * p.gps_slow_error_std_m * self.rng.standard_normal(2)
        self.state = replace(
            s, east_m=east, north_m=north, yaw_rad=yaw, yaw_rate_rad_s=r, rudder_angle_rad=delta,
            water_speed_mps=v, rudder_rate_rad_s=rate, time_s=s.time_s + dt,
        )
        return self.state

    def sensors(self) -> SensorReadings:
        p, s = self.params, self.state
        ve, vn = s.velocity_enu_mps
        noise = self.rng.standard_normal(5)
        return SensorReadings(
            gps_east_m=s.east_m + self.gps_error_m[0] + p.gps_fast_noise_std_m * noise[0],
            gps_north_m=s.north_m + self.gps_error_m[1] + p.gps_fast_noise_std_m * noise[1],
            gps_velocity_east_mps=ve + p.current_east_mps + p.gps_velocity_noise_std_mps * noise[2],
            gps_velocity_north_mps=vn + p.current_north_mps + p.gps_velocity_noise_std_mps * noise[3],
            rudder_angle_rad=s.rudder_angle_rad + p.rudder_angle_noise_std_rad * noise[4],
            heading_rad=s.yaw_rad,
            water_speed_mps=s.water_speed_mps,
        )
