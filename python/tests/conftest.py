"""Shared records: the shipped pendulum, run once by the Rust pipeline (``ltvid.run``)."""

from pathlib import Path

import numpy as np
import pytest

import ltvid

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def pendulum(tmp_path_factory):
    """The pendulum's small-signal record ``(u, y, ts)`` from ``configs/pendulum.toml``
    (``data.csv`` minus its trends), with the run's summary."""
    out = tmp_path_factory.mktemp("pendulum")
    summary, directory = ltvid.run(ROOT / "configs" / "pendulum.toml", out=out / "run")
    data = np.genfromtxt(Path(directory) / "data.csv", delimiter=",", names=True)
    u = data["u"] - data["u_trend"]
    y = data["y"] - data["y_trend"]
    t = data["t"]
    ts = (t[-1] - t[0]) / (len(t) - 1)
    return u, y, ts, summary
