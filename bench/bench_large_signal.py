"""Benchmark: intercepts from 2, 5 and 10 m at the envelope's speeds, the large-signal structures side by side.

Issue 20, item 3. For each envelope plant (params/plants/, at its identified
model: the pilot's passes at 1.5, 2.5, 3.5 m/s, OKID + ERA/DC order 4, as
bench/bench_envelope.py does), atlantis-design's default design (OKID's G,
current form, the trim state) with y_max chosen for tracking (the smallest
of the grid keeping a delay margin of one GNC period and coming back through
the governor: no 0.3 m floor) flies each structure from 2, 5 and 10 m off a
straight line at 1, 1.5, 2, 2.5, 3 and 3.5 m/s for --duration-s (seed 1):

- ``lqr``: the LQR alone, saturated at the rate limit (ControlLoop, no clip);
- ``clip``: today's clip of the cross-track at 5 m (ControlLoop, governor off);
- ``governor``: the reference governor (core.control.governor; ControlLoop's default);
- ``mpc``: a constrained MPC on the identified model in the pre-stabilized
  form u = -K x + v (condensed QP over v, hard rate limit, soft rudder-angle and
  azimuth limits, the LQR whenever v = 0 is feasible), solved by OSQP through
  casadi (the kept QP solver: casadi is in requirements.lock, osqp itself is not).

    python3 scripts/atlantis.py bench large_signal                     # 4 plants x 4 structures x 6 speeds x 3 starts
    python3 scripts/atlantis.py bench large_signal -- --plants nominal --structures clip governor --processes 1

Figures per run: settle (s, the first time |TSE| <= 0.5 m), overshoot past
the line (m), the largest |TSE| over the last 50 s (a limit cycle when > 1 m;
lost when |TSE| > 2 m after 60 s), the rate-limited fraction of the steps
after 60 s (steady tracking) and of all steps, and the controller's compute
per GNC step (ms, p50 and max, this machine, shared: figures, not a test).
Writes out/bench/large_signal.json.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_envelope import Condition, east_line, identified_model  # noqa: E402
from cells import add_options, cells  # noqa: E402

from atlantis_gnc.core.control import (  # noqa: E402
    ControlInput,
    ControllerDesign,
    ControllerKind,
    ControlLoop,
    EstimatorForm,
    LqgController,
)
from atlantis_gnc.core.control.governor import DEFAULT_GOVERNOR, GovernorSettings  # noqa: E402
from atlantis_gnc.core.model import Normalization, SpeedNormalization  # noqa: E402
from atlantis_gnc.core.navigation import TrackError  # noqa: E402
from atlantis_gnc.tools.design import MARGIN_GRID_M, default_cross_track_max, default_disturbances  # noqa: E402
from atlantis_sim.core.offline import run_offline  # noqa: E402

RATE_LIMIT = math.radians(25.0)
SPEEDS_MPS = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
STARTS_M = (2.0, 5.0, 10.0)
STRUCTURES = ("lqr", "clip", "governor", "mpc")
PLANTS = ("nominal", "stall-misaligned", "lazy-yaw", "strong-rudder")
SETTLE_S = 60.0
TAIL_S = 50.0
INSIDE_M = 0.5
LIMIT_CYCLE_M = 1.0
LOST_M = 2.0
FLIGHT_SEED = 1
CELL_BOUND_S = 1800.0


class MpcLaw:
    """The constrained MPC (pre-stabilized form) on the design's augmented model; OSQP through casadi, set up once.

    With u_j = -K_a x_j + v_j and P the DARE solution of the LQR, the LQR's cost equals x_0' P x_0 +
    sum_j v_j' (R + B' P B) v_j: the QP min sum v_j^2 + w (s_delta + s_psi) subject to |u_j| <= u_lim (hard),
    |delta_j| <= delta_lim + s_delta_j, |psi_j| <= psi_lim + s_psi_j (j = 1..N) is the LQR when v = 0 is
    feasible (then no QP is solved).
    """

    def __init__(self, design: ControllerDesign, *, horizon: int = 40, settings: GovernorSettings = DEFAULT_GOVERNOR,
                 slack_weight: float = 1e3) -> None:
        import casadi

        self.design, self.settings = design, settings
        self.controller = LqgController(design)
        a, b, c, _, k = design.matrices()
        n, nn = a.shape[0], horizon
        phi = a - b @ k
        powers = [np.eye(n)]
        for _ in range(nn):
            powers.append(phi @ powers[-1])
        s_v = np.zeros(((nn + 1) * n, nn))
        for j in range(1, nn + 1):
            for i in range(j):
                s_v[j * n:(j + 1) * n, i] = (powers[j - 1 - i] @ b)[:, 0]
        self.u_x = np.vstack([-k @ powers[j] for j in range(nn)])
        self.u_v = np.vstack([-k @ s_v[j * n:(j + 1) * n] for j in range(nn)]) + np.eye(nn)
        self.d_x = np.vstack([c[2:3] @ powers[j] for j in range(1, nn + 1)])
        d_v = np.vstack([c[2:3] @ s_v[j * n:(j + 1) * n] for j in range(1, nn + 1)])
        self.p_x = np.vstack([c[1:2] @ powers[j] for j in range(1, nn + 1)])
        p_v = np.vstack([c[1:2] @ s_v[j * n:(j + 1) * n] for j in range(1, nn + 1)])
        eye, zero = np.eye(nn), np.zeros((nn, nn))
        self.a_cons = np.vstack([np.hstack([self.u_v, zero, zero]), np.hstack([d_v, -eye, zero]),
                                 np.hstack([d_v, eye, zero]), np.hstack([p_v, zero, -eye]), np.hstack([p_v, zero, eye])])
        self.h = scipy_block_diag(eye, 1e-6 * eye, 1e-6 * eye)
        self.g = np.concatenate([np.zeros(nn), np.full(2 * nn, slack_weight)])
        self.lbx = np.concatenate([np.full(nn, -np.inf), np.zeros(2 * nn)])
        self.ubx = np.full(3 * nn, np.inf)
        self.nn = nn
        self.solver = casadi.conic("mpc", "osqp", {"h": casadi.DM(self.h).sparsity(), "a": casadi.DM(self.a_cons).sparsity()},
                                   {"osqp": {"verbose": False, "eps_abs": 1e-4, "eps_rel": 1e-4, "max_iter": 400,
                                             "polish": False}, "warm_start_primal": True, "error_on_fail": False})
        self.solve_ms: list[float] = []
        self.fallbacks = 0
        self._x0: Any = None

    def command(self, y: np.ndarray, speed_mps: float) -> float:
        result = self.controller.step(y)
        x = np.asarray(result.x_hat_filtered)
        s, nn = self.settings, self.nn
        lim = s.rudder_rate_fraction * self.design.rudder_rate_limit_rad_s
        psi = s.azimuth_max_rad / max(speed_mps, self.design.model.speed_floor_mps) ** \
            self.design.model.normalization.azimuth_power
        u0, d0, p0 = self.u_x @ x, self.d_x @ x, self.p_x @ x
        lqr = float(-(self.design.matrices()[4] @ x)[0])
        if np.all(np.abs(u0) <= lim) and np.all(np.abs(d0) <= s.rudder_angle_max_rad) and np.all(np.abs(p0) <= psi):
            u = lqr
        else:
            inf = np.full(nn, np.inf)
            lba = np.concatenate([-lim - u0, -inf, -s.rudder_angle_max_rad - d0, -inf, -psi - p0])
            uba = np.concatenate([lim - u0, s.rudder_angle_max_rad - d0, inf, psi - p0, inf])
            t0 = time.perf_counter()
            sol = self.solver(h=self.h, g=self.g, a=self.a_cons, lba=lba, uba=uba, lbx=self.lbx, ubx=self.ubx,
                              **({} if self._x0 is None else {"x0": self._x0}))
            self.solve_ms.append(1000 * (time.perf_counter() - t0))
            v = np.asarray(sol["x"]).ravel()
            if not np.all(np.isfinite(v[:1])):
                self.fallbacks += 1
                u = lqr
            else:
                self._x0 = sol["x"]
                u = lqr + float(v[0])
        u = float(np.clip(u, -self.design.rudder_rate_limit_rad_s, self.design.rudder_rate_limit_rad_s))
        self.controller.command_sent(u)
        return u


def scipy_block_diag(*blocks: np.ndarray) -> np.ndarray:
    import scipy.linalg

    return np.asarray(scipy.linalg.block_diag(*blocks))


def make_law(structure: str, design: ControllerDesign) -> tuple[Callable[[TrackError], float], list[float], Any]:
    """The structure's law on the offline loop's track errors, the per-step compute times (ms), its state."""
    times: list[float] = []
    if structure == "mpc":
        mpc = MpcLaw(design)

        def mpc_law(e: TrackError) -> float:
            t0 = time.perf_counter()
            if not e.valid:
                u = 0.0
            else:
                y = np.array([e.cross_track_normalized, e.azimuth_error_normalized, e.rudder_angle_rad])
                u = mpc.command(y, e.normalization_speed_mps or e.speed_mps)
            times.append(1000 * (time.perf_counter() - t0))
            return u

        return mpc_law, times, mpc
    if structure == "governor":
        loop = ControlLoop(design)
    else:
        loop = ControlLoop(design, governor=GovernorSettings(enabled=False),
                           cross_track_limit_m=5.0 if structure == "clip" else 1e9)
    clock = itertools.count()

    def law(e: TrackError) -> float:
        stamp = next(clock) * 200_000_000
        c = ControlInput.from_track_error(e, stamp, line_id=1, normalization=int(Normalization.EXACT))
        t0 = time.perf_counter()
        d = loop.step(c, stamp)
        times.append(1000 * (time.perf_counter() - t0))
        return 0.0 if d is None else d.rudder_rate_rad_s

    return law, times, loop


def plant_cell(item: tuple[str, list[str], float, float | None]) -> dict[str, Any]:
    """One plant: identify, design (y_max for tracking), fly every structure at every speed and start."""
    preset_name, structures, duration_s, given_m = item
    condition = Condition(preset_name, preset_name, {"cruise_speed_mps": 2.0})
    model = identified_model(condition, seed=1000)
    y_max, design, margins = default_cross_track_max(
        model, kind=ControllerKind.LQG, design_speed_mps=2.0, rudder_rate_max_rad_s=RATE_LIMIT, form=EstimatorForm.CURRENT,
        disturbances=default_disturbances(2.0), grid_m=MARGIN_GRID_M if given_m is None else (given_m,),
        starts_m=STARTS_M if given_m is None else ())
    rows: list[dict[str, Any]] = []
    for structure in structures:
        for v in SPEEDS_MPS:
            for start in STARTS_M:
                law, times, state = make_law(structure, design)
                plant = Condition(preset_name, preset_name, {"cruise_speed_mps": v}).load().build(seed=FLIGHT_SEED)
                plant.state = replace(plant.state, north_m=start)
                run = run_offline(plant, east_line(), law, duration_s=duration_s,
                                  normalization=SpeedNormalization(Normalization.EXACT))
                tse = run.true_cross_track_m
                t = run.time_s
                finite = bool(np.all(np.isfinite(tse)))
                inside = np.flatnonzero(np.abs(tse) <= INSIDE_M)
                side = np.sign(tse[0]) if tse[0] != 0 else 1.0
                tail = t >= t[-1] - TAIL_S
                steady = t >= SETTLE_S
                at_limit = np.abs(run.command_rad_s) >= RATE_LIMIT * 0.999
                rows.append({
                    "plant": preset_name, "structure": structure, "speed_mps": v, "start_m": start,
                    "settle_s": float(t[inside[0]]) if inside.size else math.inf,
                    "overshoot_m": float(max(0.0, -np.min(side * tse))) if finite else math.inf,
                    "tail_max_m": float(np.max(np.abs(tse[tail]))) if finite else math.inf,
                    "worst_after_settling_m": float(np.max(np.abs(tse[steady]))) if finite else math.inf,
                    "tail_tse_std_m": float(np.std(tse[tail])) if finite else math.inf,
                    "steady_rate_limited_fraction": float(np.mean(at_limit[steady])),
                    "rate_limited_fraction": float(np.mean(at_limit)),
                    "ms_per_step_p50": float(np.percentile(times, 50)), "ms_per_step_max": float(np.max(times)),
                    "limit_cycle": (not finite) or bool(np.max(np.abs(tse[tail])) > LIMIT_CYCLE_M),
                    "lost": (not finite) or bool(np.max(np.abs(tse[steady])) > LOST_M),
                    **({"qp_solves": len(state.solve_ms), "qp_ms_max": float(max(state.solve_ms, default=0.0)),
                        "qp_fallbacks": state.fallbacks} if structure == "mpc" else {}),
                    **({"captures": state.governor.captures, "relaxed_steps": state.governor.relaxed_steps,
                        "held_steps": state.governor.held_steps}
                       if structure == "governor" and state.governor is not None else {}),
                })
    return {"plant": preset_name, "order": model.n_states, "cross_track_max_m": y_max,
            "delay_margin_s": margins.delay_margin_s, "rows": rows}


def summary_lines(result: dict[str, Any], structures: list[str]) -> list[str]:
    lines = [f"{result['plant']}: order {result['order']}, y_max {result['cross_track_max_m']:g} m (delay margin "
             f"{result['delay_margin_s']:.3f} s)"]
    for s in structures:
        rows = [r for r in result["rows"] if r["structure"] == s]
        if not rows:
            continue
        cycles = sum(r["limit_cycle"] for r in rows)
        lost = sum(r["lost"] for r in rows)
        settle = [r["settle_s"] for r in rows if math.isfinite(r["settle_s"])]
        lines.append(f"  {s:9s} limit cycles {cycles:2d}/{len(rows)}, lost {lost:2d}/{len(rows)}, settle median "
                     f"{np.median(settle) if settle else math.nan:5.1f} s max {max(settle, default=math.nan):5.1f} s, "
                     f"overshoot max {max(r['overshoot_m'] for r in rows):5.2f} m, steady rate-limited mean "
                     f"{np.mean([r['steady_rate_limited_fraction'] for r in rows]):.3f} max "
                     f"{max(r['steady_rate_limited_fraction'] for r in rows):.3f}, ms/step p50 "
                     f"{np.median([r['ms_per_step_p50'] for r in rows]):.3f} max {max(r['ms_per_step_max'] for r in rows):.2f}")
    return lines


def table_lines(result: dict[str, Any]) -> list[str]:
    lines = [f"  {'structure':9s} {'V':>4s} {'from':>5s} {'settle':>7s} {'oversh':>6s} {'tail':>6s} {'std':>6s} "
             f"{'rl_st':>6s} {'rl_all':>6s} {'ms50':>6s} {'msmax':>6s}"]
    for r in result["rows"]:
        lines.append(f"  {r['structure']:9s} {r['speed_mps']:4.1f} {r['start_m']:5.1f} {r['settle_s']:7.1f} "
                     f"{r['overshoot_m']:6.2f} {r['tail_max_m']:6.2f} {r['tail_tse_std_m']:6.3f} "
                     f"{r['steady_rate_limited_fraction']:6.3f} {r['rate_limited_fraction']:6.3f} "
                     f"{r['ms_per_step_p50']:6.3f} {r['ms_per_step_max']:6.2f}"
                     + (" LIMIT CYCLE" if r["limit_cycle"] else "") + (" LOST" if r["lost"] else ""))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="*", default=list(PLANTS))
    parser.add_argument("--structures", nargs="*", choices=STRUCTURES, default=list(STRUCTURES))
    parser.add_argument("--duration-s", type=float, default=150.0)
    parser.add_argument("--cross-track-max-m", type=float, default=None,
                        help="fly this y_max instead of the tool's choice (its delay margin must still be one GNC period)")
    parser.add_argument("--table", action="store_true", help="print every run, not only the summary per structure")
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench" / "large_signal.json")
    add_options(parser)
    args = parser.parse_args(argv)
    if args.duration_s <= SETTLE_S + 10.0:
        parser.error(f"--duration-s must be longer than {SETTLE_S + 10:g} s; found {args.duration_s:g}")
    started = time.monotonic()
    with cells(parser, args) as runner:
        values = runner.map(plant_cell, [(p, list(args.structures), args.duration_s, args.cross_track_max_m) for p in args.plants],
                            labels=list(args.plants), bound_s=CELL_BOUND_S * args.duration_s / 150.0)
    results = [v for v in values if v is not None]
    for result in results:
        print("\n".join(summary_lines(result, list(args.structures))))
        if args.table:
            print("\n".join(table_lines(result)))
    out = {"plants": {r["plant"]: r for r in results},
           "settings": {"speeds_mps": SPEEDS_MPS, "starts_m": STARTS_M, "duration_s": args.duration_s,
                        "settle_s": SETTLE_S, "tail_s": TAIL_S, "limit_cycle_m": LIMIT_CYCLE_M, "lost_m": LOST_M,
                        "flight_seed": FLIGHT_SEED, "governor": vars(GovernorSettings()),
                        "wall_s": round(time.monotonic() - started, 1)}}
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(out, indent=1, default=float))
    print(f"wrote {args.output}")
    return runner.exit_code()


if __name__ == "__main__":
    sys.exit(main())
