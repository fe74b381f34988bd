"""Model demo: take off, hover, then a 10 m step north; prints the settling figures, writes a plot.

Run with ``python -m fcdapf_mav.demo [--out DIR]``. It flies one vehicle of the paper's 12-state
model under the emulated autopilot's cascaded controller (no MAVLink), at 500 Hz in vehicle time.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from fcdapf_mav.control.api import SP_POS, SP_YAW, Behaviour
from fcdapf_mav.control.fleet import Fleet
from fcdapf_mav.state import POS, PSI, THETA, VN, X


def fly(step_m: float = 10.0, alt_m: float = 5.0) -> dict[str, np.ndarray]:
    """Fly takeoff -> 3 s hover -> a ``step_m`` north step; return time series sampled at 50 Hz."""
    fleet = Fleet(1)
    fleet.arm(0)
    fleet.set_behaviour(0, Behaviour.TAKEOFF, alt_m=alt_m)
    per_sample = 10  # 10 x 2 ms = 50 Hz samples
    t, x, w, phase = [], [], [], []
    step_at = None
    while fleet.t_s < 30.0:
        if step_at is None and fleet.behaviour_done[0] and fleet.t_s > 3.0:
            step_at = fleet.t_s + 3.0  # hover 3 s after the takeoff completes
        stepping = fleet.behaviour[0] == Behaviour.SETPOINT
        if step_at is not None and fleet.t_s >= step_at and not stepping:
            target = fleet.state[0, POS] + np.array([step_m, 0.0, 0.0])
            fleet.set_behaviour(0, Behaviour.SETPOINT)
            fleet.set_setpoint(0, SP_POS | SP_YAW, pos_ned=target, yaw_rad=0.0)
        fleet.step(per_sample)
        t.append(fleet.t_s)
        x.append(fleet.state[0].copy())
        w.append(fleet.omega[0].copy())
        phase.append(0 if step_at is None or fleet.t_s < step_at else 1)
    return {
        "t": np.array(t),
        "x": np.array(x),
        "omega": np.array(w),
        "phase": np.array(phase),
        "step_at": np.array(step_at if step_at is not None else np.nan),
        "energy_j": np.array(fleet.energy_j[0]),
    }


def figures(run: dict[str, np.ndarray], step_m: float = 10.0) -> dict[str, float]:
    """Settling time (to within 0.5 m, counted from the step), overshoot and peak values."""
    t, x = run["t"], run["x"]
    after = run["phase"] == 1
    if not after.any():
        raise RuntimeError("the step was never commanded: takeoff did not complete in 30 s")
    t0 = float(run["step_at"])
    start = x[after][0, X]
    err = x[after][:, X] - (start + step_m)
    outside = np.nonzero(np.abs(err) > 0.5)[0]
    settle = float(t[after][outside[-1]] - t0) if outside.size else 0.0
    return {
        "settling_time_s": settle,
        "overshoot_pct": float(max(0.0, err.max()) / step_m * 100.0),
        "peak_speed_m_s": float(np.abs(x[after][:, VN]).max()),
        "peak_tilt_deg": float(np.degrees(np.abs(x[after][:, THETA]).max())),
        "final_error_m": float(abs(err[-1])),
        "yaw_drift_deg": float(np.degrees(np.abs(x[:, PSI]).max())),
        "energy_kj": float(run["energy_j"]) / 1000.0,
    }


def plot(run: dict[str, np.ndarray], path: Path) -> None:
    """Write position, attitude and rotor-speed traces to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, x = run["t"], run["x"]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(t, x[:, X], label="north (m)")
    ax[0].plot(t, -x[:, 2], label="altitude (m)")
    ax[0].axvline(float(run["step_at"]), color="grey", ls=":", label="step")
    ax[0].legend()
    ax[0].set_ylabel("m")
    ax[1].plot(t, np.degrees(x[:, THETA]), label="pitch (deg)")
    ax[1].legend()
    ax[1].set_ylabel("deg")
    ax[2].plot(t, run["omega"], label=["w1 front", "w2 right", "w3 rear", "w4 left"])
    ax[2].legend(ncol=4, fontsize=8)
    ax[2].set_ylabel("rad/s")
    ax[2].set_xlabel("vehicle time (s)")
    fig.suptitle("12-state quadrotor: takeoff, hover, 10 m step north")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fcdapf_mav.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder")
    args = parser.parse_args(argv)
    run = fly()
    figs = figures(run)
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / "step_response.png"
    plot(run, png)
    print("10 m step north at 5 m altitude (Corke quadrotor, PX4-like cascade, dt = 2 ms):")
    for key, value in figs.items():
        print(f"  {key:18s} {value:8.2f}")
    print(f"plot: {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
