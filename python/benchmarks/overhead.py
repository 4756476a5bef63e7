"""The Python layer's cost and fit_many's speed-up, on the shipped pendulum record
(docs/benchmarks.md, "Python"):

    python python/benchmarks/overhead.py

- ``ltvid.fit`` against the compiled ``_ltvid.fit`` alone (the same resolved options),
  interleaved, 41 times each: the medians and their ratio;
- 32 records (the record with sensor noise at 32 seeds, GTLS): a Python loop of
  ``ltvid.fit`` against ``ltvid.fit_many``, best of 3.
"""

import tempfile
import time
from pathlib import Path

import numpy as np

import ltvid
from ltvid import _ltvid, _options

ROOT = Path(__file__).resolve().parents[2]
OPTIONS = dict(band_hz=(0.01, 4.0), varying=("a0",), length_scale_s=80.0)


def main() -> None:
    with tempfile.TemporaryDirectory() as directory:
        _, out = ltvid.run(ROOT / "configs" / "pendulum.toml", out=Path(directory) / "run")
        data = np.genfromtxt(Path(out) / "data.csv", delimiter=",", names=True)
    u, y, t = data["u"] - data["u_trend"], data["y"] - data["y_trend"], data["t"]
    ts = (t[-1] - t[0]) / (len(t) - 1)
    resolved = _options(
        (0.01, 4.0), 2, 0, ("a0",), None, 80.0, "auto", "gtls", "band_limited", 10, None, True, None
    )
    compiled, python = [], []
    for _ in range(41):
        start = time.perf_counter()
        _ltvid.fit(u, y, ts, resolved)
        compiled.append(time.perf_counter() - start)
        start = time.perf_counter()
        ltvid.fit(u, y, ts, **OPTIONS)
        python.append(time.perf_counter() - start)
    c, p = np.median(compiled), np.median(python)
    print(f"compiled fit {1e3 * c:.2f} ms, ltvid.fit {1e3 * p:.2f} ms (median of 41): "
          f"overhead {100 * (p / c - 1):+.1f} %")
    rng = np.random.default_rng(1)
    records = [(u, y + 1e-3 * rng.standard_normal(len(y)), ts) for _ in range(32)]

    def best(f):
        times = []
        for _ in range(3):
            start = time.perf_counter()
            f()
            times.append(time.perf_counter() - start)
        return min(times)

    loop = best(lambda: [ltvid.fit(*r, **OPTIONS) for r in records])
    many = best(lambda: ltvid.fit_many(records, **OPTIONS))
    print(f"32 records: Python loop {loop:.3f} s, fit_many {many:.3f} s: {loop / many:.2f}x")


if __name__ == "__main__":
    main()
