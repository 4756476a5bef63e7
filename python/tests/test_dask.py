"""examples/python/fleet_dask.py on a LocalCluster of 2 worker processes: 20 records, the
rows equal to the serial ones exactly; and ``client.map(ltvid.fit, ...)`` itself."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import ltvid

distributed = pytest.importorskip("dask.distributed")
ROOT = Path(__file__).resolve().parents[2]


def load_example():
    spec = importlib.util.spec_from_file_location(
        "fleet_dask", ROOT / "examples" / "python" / "fleet_dask.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_fleet_on_two_workers_equals_the_serial_fits(pendulum):
    fleet = load_example()
    u, y, ts, _ = pendulum
    records = fleet.noisy_records(u, y, ts, 20)
    bad = y.copy()
    bad[5] = np.nan
    records[7] = (u, bad, ts)
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    with cluster, distributed.Client(cluster) as client:
        rows = fleet.fleet_table(client, records, **fleet.OPTIONS)
        estimates = client.gather(
            client.map(ltvid.fit, *zip(*records[:3]), **fleet.OPTIONS, pure=False)
        )
    serial = [fleet.row(*record, **fleet.OPTIONS) for record in records]
    assert rows == serial
    assert "non-finite value (NaN) at sample 5" in rows[7]["error"]
    assert sum(r["error"] is None for r in rows) == 19
    for estimate, record in zip(estimates, records[:3]):
        alone = ltvid.fit(*record, **fleet.OPTIONS)
        assert estimate.constants == alone.constants
        assert np.array_equal(estimate.coefficients["a0"], alone.coefficients["a0"])
