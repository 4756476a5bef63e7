"""ltvid from Python in a few lines: the shipped pendulum simulated by ltvid, its LTV model
fitted, a0(t) with its ±2σ band and the frozen poles over time plotted with matplotlib.

    python examples/python/quickstart.py [OUTPUT.png]
"""

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: write a file, open no window
import matplotlib.pyplot as plt
import numpy as np

import ltvid

ROOT = Path(__file__).resolve().parents[2]


def main(output: Path) -> None:
    # 1. A record: the pendulum under PID along a ramp plus a multisine (or load your own
    #    u, y and sample time, and detrend them with ltvid.detrend).
    with tempfile.TemporaryDirectory() as directory:
        _, out = ltvid.run(ROOT / "configs" / "pendulum.toml", out=Path(directory) / "run")
        data = np.genfromtxt(Path(out) / "data.csv", delimiter=",", names=True)
    u, y, t = data["u"] - data["u_trend"], data["y"] - data["y_trend"], data["t"]
    ts = (t[-1] - t[0]) / (len(t) - 1)

    # 2. The model a2 y'' + a1 y' + a0(t) y = u on the excited band.
    estimate = ltvid.fit(u, y, ts, band_hz=(0.01, 4.0), varying=("a0",), length_scale_s=80.0)
    print("a2 = {:.5f} ± {:.1e}, a1 = {:.5f} ± {:.1e}".format(
        *estimate.constants["a2"], *estimate.constants["a1"]))

    # 3. a0(t) with ±2σ, and the frozen poles.
    times = np.linspace(0.0, estimate.t[-1], 400)
    poles, _, _ = estimate.poles(times)
    a0, std = estimate.coefficients["a0"], estimate.std["a0"]
    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    left.fill_between(estimate.t, a0 - 2 * std, a0 + 2 * std, alpha=0.3, label="±2σ")
    left.plot(estimate.t, a0, label="a0(t)")
    left.set(xlabel="t (s)", ylabel="a0 (N m / rad)", title="a0(t) of the pendulum")
    left.legend()
    for branch in poles.T:  # poles is [time, branch]
        right.plot(branch.real, branch.imag, ".", markersize=2)
    right.axvline(0.0, color="grey", linewidth=0.8)
    right.set(xlabel="Re (1/s)", ylabel="Im (1/s)", title="frozen poles over time")
    figure.tight_layout()
    figure.savefig(output, dpi=100)
    print(f"wrote {output}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("quickstart.png"))
