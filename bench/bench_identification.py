"""Benchmark: OKID + ERA/DC on one hour of 5 Hz data with p = 80 (issue 3).

Prints wall time per stage and the peak memory of the process. Run with
`make bench` or `python3 scripts/atlantis.py bench identification`.
"""

from __future__ import annotations

import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "atlantis_gnc" / "test"))

from gnc_systems import boat_model, simulate_records  # noqa: E402

from atlantis_gnc.core.identification import identify  # noqa: E402
from atlantis_gnc.core.okid import observer_markov_parameters  # noqa: E402

HOUR_SAMPLES = 3600 * 5


def main() -> None:
    plant = boat_model(damping=0.0)
    passes = 12
    records = simulate_records(
        plant, count=passes, samples=HOUR_SAMPLES // passes, seed=0, output_noise=1e-3, process_noise=1e-3
    )
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    observer_markov_parameters(records, p=80)
    t1 = time.perf_counter()
    result = identify(records, p=80)
    t2 = time.perf_counter()
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(f"identification: {HOUR_SAMPLES} samples (1 h at 5 Hz) in {passes} passes, p = 80, 1 input, 3 outputs")
    print(f"identification: OKID least squares {t1 - t0:.2f} s; OKID + ERA/DC + G {t2 - t1:.2f} s")
    print(f"identification: order {result.model.n_states}, peak RSS {rss1 / 1024:.0f} MiB (+{(rss1 - rss0) / 1024:.0f} MiB)")
    poles = np.sort(np.abs(result.model.poles()))
    print(f"identification: |poles| {np.round(poles, 4).tolist()} (true {np.round(np.sort(np.abs(plant.poles())), 4).tolist()})")


if __name__ == "__main__":
    main()
