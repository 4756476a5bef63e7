"""Many records on a Dask cluster: fit each with ltvid and gather one table row per record.

The records here are the shipped pendulum's (configs/pendulum.toml, run once by ltvid) with
independent sensor noise added at N seeds, standing in for a fleet of robots or a lab's
cells. Dask is the engine: ``client.map`` sends ``ltvid.fit`` (through ``row``) to the
workers; nothing here schedules work itself.

    python examples/python/fleet_dask.py                       # a LocalCluster, 2 workers
    python examples/python/fleet_dask.py --records 200 --scheduler tcp://HOST:8786

With ``--scheduler`` it connects to an existing cluster (``dask scheduler`` and
``dask worker`` started elsewhere, each worker with ``pip install ./python``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import ltvid

ROOT = Path(__file__).resolve().parents[2]
OPTIONS = dict(band_hz=(0.01, 4.0), varying=("a0",), length_scale_s=80.0, method="gtls")


def pendulum_record(directory: Path):
    """The pendulum's small-signal record ``(u, y, ts)``, simulated by ltvid."""
    _, out = ltvid.run(ROOT / "configs" / "pendulum.toml", out=Path(directory) / "pendulum")
    data = np.genfromtxt(Path(out) / "data.csv", delimiter=",", names=True)
    t = data["t"]
    return data["u"] - data["u_trend"], data["y"] - data["y_trend"], (t[-1] - t[0]) / (len(t) - 1)


def noisy_records(u, y, ts, count: int, noise_std: float = 1e-3):
    """``count`` copies of the record with sensor noise of ``noise_std`` rad at seeds 0..count-1."""
    return [
        (u, y + noise_std * np.random.default_rng(seed).standard_normal(len(y)), ts)
        for seed in range(count)
    ]


def row(u, y, ts, **options) -> dict:
    """One record's row: its constants with their std and its noise level, or its error."""
    try:
        estimate = ltvid.fit(u, y, ts, **options)
    except ltvid.LtvidError as error:
        return {"error": str(error)}
    noise = estimate.diagnostics["sensor_noise_variance"]
    return {
        "a1": estimate.constants["a1"][0],
        "a1_std": estimate.constants["a1"][1],
        "a2": estimate.constants["a2"][0],
        "a2_std": estimate.constants["a2"][1],
        "sensor_noise_std": None if noise is None else float(np.sqrt(noise)),
        "error": None,
    }


def fleet_table(client, records, **options) -> list:
    """The rows of ``records`` computed on ``client``'s workers, in order."""
    us, ys, tss = zip(*records)
    # The arrays go to the workers once, as data, not inside the task graph (which Dask
    # warns about when it grows large).
    us, ys = client.scatter(list(us)), client.scatter(list(ys))
    futures = client.map(row, us, ys, tss, **options, pure=False)
    return client.gather(futures)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=40)
    parser.add_argument("--scheduler", help="address of an existing Dask scheduler")
    args = parser.parse_args()
    from dask.distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as directory:
        records = noisy_records(*pendulum_record(Path(directory)), args.records)
    if args.scheduler:
        client = Client(args.scheduler)
    else:
        client = Client(LocalCluster(n_workers=2, threads_per_worker=1))
    with client:
        rows = fleet_table(client, records, **OPTIONS)
    print("record  a2 (std)              a1 (std)             sensor noise std")
    for k, r in enumerate(rows[:10]):
        if r["error"]:
            print(f"{k:6d}  error: {r['error']}")
        else:
            print(
                f"{k:6d}  {r['a2']:.5f} ({r['a2_std']:.1e})  {r['a1']:.4f} ({r['a1_std']:.1e})"
                f"  {r['sensor_noise_std']}"
            )
    ok = [r for r in rows if not r["error"]]
    a2 = np.array([r["a2"] for r in ok])
    print(f"{len(ok)} of {len(rows)} fitted; a2 mean {a2.mean():.5f}, spread {a2.std():.1e}")


if __name__ == "__main__":
    main()
