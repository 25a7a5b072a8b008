"""Batches as tasks on a local Dask cluster of 2 worker processes: same archive as in-process."""

from __future__ import annotations

import os

import pytest
import xarray as xr

pytest.importorskip("distributed")

from test_ensembles_run import SPEC, OscillatorRunner, without_history, write_spec  # noqa: E402
from tiltti.ensembles import archive  # noqa: E402
from tiltti.ensembles.distributed import DaskExecutor, dask_client  # noqa: E402
from tiltti.ensembles.run import run_ensemble  # noqa: E402
from tiltti.ensembles.spec import load_spec  # noqa: E402


def _worker_state():
    from tiltti.kernels.runtime import taichi_settings

    settings = taichi_settings()
    return os.getpid(), None if settings is None else settings.threads


@pytest.fixture(scope="module")
def client():
    """One local cluster of 2 worker processes for this module, shut down after it."""
    with dask_client(workers=2) as local_client:
        yield local_client


def test_local_cluster_run_equals_in_process_run(tmp_path, client):
    spec = load_spec(write_spec(tmp_path, SPEC.replace("batch_size = 5", "batch_size = 2")))
    in_process = run_ensemble(spec, OscillatorRunner(), tmp_path / "local" / "out.nc",
                              progress=False)
    workers = client.run(_worker_state)
    distributed_run = run_ensemble(spec, OscillatorRunner(), tmp_path / "dask" / "out.nc",
                                   executor=DaskExecutor(client, OscillatorRunner),
                                   progress=False)
    # two worker processes, each with its own Taichi runtime (one thread, as the worker has)
    assert len(workers) == 2
    assert len({pid for pid, _ in workers.values()} | {os.getpid()}) == 3
    expected_threads = int(os.environ.get("TILTTI_THREADS", 1))
    assert all(threads == expected_threads for _, threads in workers.values())
    assert len(distributed_run.batches_run) == 6
    xr.testing.assert_identical(without_history(archive.read_netcdf(distributed_run.output)),
                                without_history(archive.read_netcdf(in_process.output)))


@pytest.mark.parametrize("kwargs, message", [
    ({}, "exactly one of"),
    ({"scheduler": "tcp://localhost:1", "workers": 2}, "exactly one of"),
    ({"workers": 0}, "workers = 0; allowed: 1 or more"),
])
def test_client_needs_one_of_scheduler_or_workers(kwargs, message):
    with pytest.raises(ValueError, match=message):
        with dask_client(**kwargs):
            pass


def test_command_runs_on_a_scheduler(tmp_path, capsys, client):
    from test_ensembles_run import _command

    spec_path = write_spec(tmp_path)
    assert _command(["run", str(spec_path), "-o", str(tmp_path / "dask.nc"),
                     "--scheduler", client.scheduler.address,
                     "--no-progress", "--runner", "test_ensembles_run:OscillatorRunner"]) == 0
    assert capsys.readouterr().out.startswith("12 cases (6 ok, 6 diverged, 0 failed); 3 batches")
    reference = run_ensemble(load_spec(spec_path), OscillatorRunner(), tmp_path / "local.nc",
                             progress=False)
    xr.testing.assert_identical(without_history(archive.read_netcdf(tmp_path / "dask.nc")),
                                without_history(archive.read_netcdf(reference.output)))
