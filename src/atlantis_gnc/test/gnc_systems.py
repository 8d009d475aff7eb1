"""Known systems and records for the core tests and benchmarks (seeded, no ROS)."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from atlantis_gnc.core.records import IoRecord
from atlantis_gnc.core.statespace import StateSpaceModel

DT_S = 0.2
LEVER_M = 3.62
YAW_LAG_S = 0.8


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    phi = scipy.linalg.expm(block * dt)
    return phi[:n, :n], phi[:n, n:]


def boat_model(*, damping: float = 0.0) -> StateSpaceModel:
    """4th-order normalized line-tracking model: Y/V^2, psi/V, a yaw lag, delta.

    damping = 0 is the marginally stable (triple-integrator) plant of the paper;
    damping > 0 moves those poles to distinct places inside the unit circle.
    """
    a = np.array([
        [-damping, 1.0, 0.0, 0.0],
        [0.0, -2.0 * damping, 1.0 / LEVER_M, 0.0],
        [0.0, 0.0, -1.0 / YAW_LAG_S, 1.0 / YAW_LAG_S],
        [0.0, 0.0, 0.0, -3.0 * damping],
    ])
    b = np.array([[0.0], [0.0], [0.0], [1.0]])
    ad, bd = zoh(a, b, DT_S)
    c = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
    return StateSpaceModel(a=ad, b=bd, c=c, d=np.zeros((3, 1)), dt_s=DT_S)


def simulate_records(
    model: StateSpaceModel,
    *,
    count: int,
    samples: int,
    seed: int,
    output_noise: float = 0.0,
    process_noise: float = 0.0,
    initial_state_std: float = 0.0,
) -> list[IoRecord]:
    """Records driven by a pseudo-random three-level rudder-rate input (like the pilot)."""
    rng = np.random.default_rng(seed)
    records = []
    for i in range(count):
        u = rng.choice([-0.4, 0.0, 0.4], size=(samples, 1))
        x = initial_state_std * rng.standard_normal(model.n_states)
        y = np.empty((samples, model.n_outputs))
        for k in range(samples):
            y[k] = model.c @ x + model.d @ u[k]
            x = model.a @ x + model.b @ u[k] + process_noise * rng.standard_normal(model.n_states)
        y += output_noise * rng.standard_normal(y.shape)
        records.append(IoRecord(u=u, y=y, dt_s=model.dt_s, name=f"pass{i}"))
    return records
