"""The paper's figures, drawn with matplotlib (Agg) for the offline tools and the demo report.

Each function takes arrays already computed by the cores and writes one PNG.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .core.records import IoRecord  # noqa: E402
from .core.shapes import FloatArray  # noqa: E402
from .core.statespace import StateSpaceModel  # noqa: E402
from .core.validation import ValidationResult, physical_outputs  # noqa: E402

__all__ = ["hankel_singular_values", "reconstruction", "pole_zero", "trajectory", "cross_track_history", "speed_sweep",
           "cross_track_histogram", "wind_and_speed", "time_series"]

PathLike = str | os.PathLike[str]


def _save(fig: plt.Figure, path: PathLike) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def hankel_singular_values(values: FloatArray, order: int, path: PathLike) -> Path:
    """Fig. 7: Hankel singular values, the chosen order marked."""
    fig, ax = plt.subplots(figsize=(6, 4))
    k = np.arange(1, len(values) + 1)
    ax.semilogy(k, values, "o-", ms=4)
    ax.axvline(order + 0.5, color="C3", ls="--", label=f"order {order}")
    ax.set(xlabel="index", ylabel="Hankel singular value", title="Hankel singular values (Fig. 7)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return _save(fig, path)


def reconstruction(record: IoRecord, check: ValidationResult, path: PathLike, names: Sequence[str],
                   model: StateSpaceModel) -> Path:
    """Fig. 8-9: a held-out pass, measured against the model's open-loop and observer reconstructions."""
    measured, units = physical_outputs(model, record, record.y)
    predicted = {"open loop": physical_outputs(model, record, check.y_open_loop)[0],
                 "observer": physical_outputs(model, record, check.y_observer)[0]}
    t = np.arange(record.n_samples) * record.dt_s
    fig, axes = plt.subplots(measured.shape[1], 1, figsize=(8, 2.2 * measured.shape[1]), sharex=True)
    axes = np.atleast_1d(axes)
    for i, ax in enumerate(axes):
        ax.plot(t, measured[:, i], "k", lw=1, label="measured")
        for label, y_hat in predicted.items():
            ax.plot(t, y_hat[:, i], lw=1, label=label)
        ax.set_ylabel(f"{names[i]} [{units[i]}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"held-out pass {record.name} (Fig. 8-9)")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def pole_zero(poles: Mapping[str, FloatArray], zeros: FloatArray, path: PathLike, title: str) -> Path:
    """Fig. 10: closed-loop poles (one set per label) and the plant's zeros in the z-plane."""
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    theta = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(theta), np.sin(theta), "k:", lw=0.8)
    for i, (label, p) in enumerate(poles.items()):
        ax.plot(np.real(p), np.imag(p), "x", color=plt.cm.viridis(i / max(1, len(poles) - 1)), label=label)
    if len(zeros):
        ax.plot(np.real(zeros), np.imag(zeros), "o", mfc="none", color="C3", label="zeros")
    ax.set(xlabel="Re z", ylabel="Im z", title=title, aspect="equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    return _save(fig, path)


def trajectory(east_m: FloatArray, north_m: FloatArray, lines_enu: Sequence[tuple[float, float, float, float]],
               path: PathLike, title: str) -> Path:
    """Fig. 11/14: the boat's track and the lines."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for e0, n0, e1, n1 in lines_enu:
        ax.plot([e0, e1], [n0, n1], "k--", lw=1)
    ax.plot(east_m, north_m, "C0", lw=1, label="true track")
    ax.set(xlabel="east [m]", ylabel="north [m]", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def time_series(series: Sequence[tuple[FloatArray, FloatArray, str, str]], *, ylabel: str, title: str,
                path: PathLike, height: float = 3.5) -> Path:
    """Lines (time s, values, colour, label) against time in one plot."""
    fig, ax = plt.subplots(figsize=(8, height))
    for t, values, colour, label in series:
        ax.plot(t, values, colour, lw=0.8, label=label)
    ax.set(xlabel="time [s]", ylabel=ylabel, title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def cross_track_history(time_s: FloatArray, measured_m: FloatArray, true_time_s: FloatArray, true_m: FloatArray,
                        path: PathLike, title: str) -> Path:
    """Fig. 12/15: cross-track error over time, as the GPS saw it (STE) and as it was (TSE)."""
    return time_series([(true_time_s, true_m, "C1", "true (TSE)"), (time_s, measured_m, "C0", "measured (STE)")],
                       ylabel="cross-track [m]", title=title, path=path)


def speed_sweep(speeds_mps: FloatArray, stds: Mapping[str, FloatArray], path: PathLike) -> Path:
    """Section 3: cross-track standard deviation against speed per controller (x at the top: diverged)."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for label, values in stds.items():
        finite = np.where(np.isfinite(values), values, np.nan)
        ax.semilogy(speeds_mps, finite, "o-", label=label)
        bad = ~np.isfinite(values)
        if bad.any():
            ax.plot(speeds_mps[bad], np.full(bad.sum(), np.nanmax(finite[np.isfinite(finite)], initial=1.0) * 2), "rx")
    ax.set(xlabel="speed [m/s]", ylabel="cross-track std [m]", title="fixed-speed vs velocity-invariant controllers (section 3)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return _save(fig, path)


def cross_track_histogram(measured_m: FloatArray, true_m: FloatArray, path: PathLike, title: str) -> Path:
    """Fig. 13/16: distribution of the cross-track error, measured and true."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    bins = np.linspace(-1.5, 1.5, 61)
    ax.hist(np.clip(true_m, -1.5, 1.5), bins=bins, alpha=0.5, color="C1", label=f"true: std {np.std(true_m):.3f} m")
    ax.hist(np.clip(measured_m, -1.5, 1.5), bins=bins, alpha=0.6, color="C0", label=f"measured: std {np.std(measured_m):.3f} m")
    ax.set(xlabel="cross-track [m]", ylabel="samples", title=title)
    ax.legend(fontsize=8)
    return _save(fig, path)


def wind_and_speed(time_s: FloatArray, wind_mps: FloatArray, speed_mps: FloatArray, path: PathLike, title: str) -> Path:
    """The gusty true wind and the boat's speed through the water under the wing sail."""
    return time_series([(time_s, wind_mps, "C2", "true wind"), (time_s, speed_mps, "C0", "boat speed")],
                       ylabel="m/s", title=title, path=path, height=3.0)
