"""Scoring a closed-loop run as the paper does: STE (the measured cross-track error
the controller sees, from the GPS) and TSE (the true cross-track error, from the
simulator's true state), each as mean and standard deviation over the
controlled straight segments."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["CrossTrackScore", "score"]


@dataclass(frozen=True)
class CrossTrackScore:
    samples: int
    cross_track_mean_m: float
    cross_track_std_m: float
    true_samples: int
    true_cross_track_mean_m: float
    true_cross_track_std_m: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def score(measured_m: Sequence[float], true_m: Sequence[float]) -> CrossTrackScore:
    """Mean and standard deviation of each; raises ValueError with no samples."""
    measured = np.asarray(measured_m, dtype=float)
    true = np.asarray(true_m, dtype=float)
    if measured.size == 0 or true.size == 0:
        raise ValueError(f"a score needs samples; found {measured.size} measured and {true.size} true")
    return CrossTrackScore(
        samples=int(measured.size), cross_track_mean_m=float(measured.mean()), cross_track_std_m=float(measured.std()),
        true_samples=int(true.size), true_cross_track_mean_m=float(true.mean()), true_cross_track_std_m=float(true.std()),
    )
