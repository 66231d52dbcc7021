"""kfc.run_grid on executors: a process pool and a two-worker Dask LocalCluster give the serial
run's records (timing fields aside), the cells and records pickle, the Rust work releases the
GIL."""

import concurrent.futures
import pickle
import threading
import time

import pytest

import kfc


def cells():
    """A small kfc-path gain sweep (built-in tracks, no files needed): 2 tracks x 2 gains."""
    base = [c for c in kfc.paper_cells(controllers=["kfc-path"], tables=["III"], runs=2) if c["track"] in ("loop", "figure8")]
    return [dict(c, config={"kfc_path": {"omega_n_radps": w, "omega_n_high_radps": w}}) for c in base for w in (3.5, 4.5)]


def test_cells_and_records_pickle_and_per_cell_configs_apply():
    grid = cells()
    assert pickle.loads(pickle.dumps(grid)) == grid
    records = kfc.run_grid(grid, no_timing=True, jobs=1)
    assert pickle.loads(pickle.dumps(records)) == records
    assert [r["config"] for r in records] == [c["config"] for c in grid]
    # Different gains, different runs.
    assert records[0]["rmse_t_m_mean"] != records[1]["rmse_t_m_mean"]
    assert all("step_us_median" not in r for r in records)


def test_the_rust_work_releases_the_gil():
    grid = kfc.paper_cells(controllers=["kfc-path"], tables=["I"], runs=1)  # about 1 s here
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    th = threading.Thread(target=ticker)
    th.start()
    t0 = time.perf_counter()
    kfc.run_grid(grid, jobs=1)
    elapsed = time.perf_counter() - t0
    stop.set()
    th.join()
    # Held GIL: the ticker would stall for the whole run; released, it ticks throughout.
    gaps = [b - a for a, b in zip(ticks, ticks[1:])]
    assert elapsed > 0.2 and max(gaps) < elapsed / 4, (elapsed, max(gaps))


def test_a_process_pool_gives_the_serial_records():
    grid = cells()
    serial = kfc.run_grid(grid, no_timing=True)
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        assert kfc.run_grid(grid, executor=pool, no_timing=True) == serial


def sweep():
    """The README's gain sweep: kfc-path on Table I's cells (the four F1tenth tracks at V_max 8,
    10, 12), natural frequency 3.5, 4.5, 5.5 rad/s, 2 runs per cell."""
    base = kfc.paper_cells(controllers=["kfc-path"], tables=["I"], runs=2)
    return [dict(c, config={"kfc_path": {"omega_n_radps": w, "omega_n_high_radps": w}}) for c in base for w in (3.5, 4.5, 5.5)]


def test_a_two_worker_dask_local_cluster_gives_the_serial_records():
    distributed = pytest.importorskip("distributed")
    grid = sweep()
    t0 = time.perf_counter()
    serial = kfc.run_grid(grid, no_timing=True, jobs=1)
    serial_s = time.perf_counter() - t0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            t0 = time.perf_counter()
            on_dask = kfc.run_grid(grid, executor=client.get_executor(), no_timing=True)
            dask_s = time.perf_counter() - t0
    print(f"{len(grid)} cells: serial (1 thread) {serial_s:.2f} s, Dask LocalCluster (2 worker processes) {dask_s:.2f} s")
    assert on_dask == serial


def test_an_error_in_a_worker_arrives_as_its_kfc_error():
    bad = dict(kfc.paper_cells(tables=["III"], runs=1)[0], track="nowhere")
    with concurrent.futures.ProcessPoolExecutor(1) as pool:
        with pytest.raises(kfc.TrackError, match="nowhere"):
            kfc.run_grid([bad], executor=pool)
