"""Records streamed to disk in chunks are the records held in memory, and the files written from
them are the files written from memory."""

import numpy as np
import pandas as pd
import pytest
from scipy.io import loadmat

from orchestrator.masters.master import MasterError, MasterOptions, run_system
from orchestrator.results import recorder
from orchestrator.results.claims import MONITORED
from orchestrator.system import vehicle_system


@pytest.fixture
def small_chunks(monkeypatch):
    monkeypatch.setattr(recorder, "CHUNK_ROWS", 250)  # 100 s of steps: a 300 s run flushes often


@pytest.mark.parametrize("native", [True, False])
def test_streamed_records_equal_the_in_memory_ones(fmu_dir, tmp_path, small_chunks, native):
    runs = {}
    for name, folder in (("memory", None), ("streamed", tmp_path / "streamed")):
        options = MasterOptions(step_s=0.2, stop_time_s=300.0, monitor=MONITORED, native_loop=native, record_dir=folder)
        runs[name] = run_system(vehicle_system("udds"), fmu_dir, options)
    memory, streamed = runs["memory"].recorder, runs["streamed"].recorder
    assert len(streamed.time) == 250 and streamed.row0 > 0  # it really streamed
    pd.testing.assert_frame_equal(memory.steps(), streamed.steps())
    pd.testing.assert_frame_equal(memory.frame(), streamed.frame())
    assert len(streamed.steps()) == 1501 and len(streamed.frame()) == 1501

    memory.write(tmp_path / "memory")
    streamed.write(tmp_path / "streamed")
    for name in ("timeseries.csv", "steps.parquet", "timeseries.parquet"):
        a = tmp_path / "memory" / name
        b = tmp_path / "streamed" / name
        if name.endswith(".csv"):
            assert a.read_bytes() == b.read_bytes()
        else:
            pd.testing.assert_frame_equal(pd.read_parquet(a), pd.read_parquet(b))
    a, b = (loadmat(tmp_path / f / "timeseries.mat") for f in ("memory", "streamed"))
    assert sorted(k for k in a if not k.startswith("__")) == sorted(k for k in b if not k.startswith("__"))
    np.testing.assert_array_equal(a["time"], b["time"])
    for field in a["battery"].dtype.names:
        np.testing.assert_array_equal(a["battery"][field][0, 0], b["battery"][field][0, 0])


def test_a_failed_streamed_run_keeps_every_step_it_made(fmu_dir, tmp_path, small_chunks):
    cycle = tmp_path / "short.csv"
    cycle.write_text("time_s,speed_mps\n0,0\n30,3\n60,0\n")
    system = vehicle_system(str(cycle), overrides={"drive_cycle.after_end": "error"})
    with pytest.raises(MasterError) as err:
        run_system(
            system, fmu_dir, MasterOptions(stop_time_s=120.0, monitor=MONITORED, record_dir=tmp_path / "records")
        )
    steps = err.value.result.steps
    assert steps["time"].iloc[-1] == pytest.approx(60.0, abs=0.2) and np.all(np.diff(steps["time"]) > 0)
    assert (tmp_path / "records" / "steps.parquet").is_file()


def test_a_long_curve_is_drawn_with_every_extreme():
    from orchestrator.results.report import envelope

    t = np.arange(100_003) * 0.2
    y = np.sin(t / 7.0) + (t == 5000.0) * 3.0 - (t == 12345.6) * 2.0
    y[50_000:50_010] = np.nan
    tt, yy = envelope(t, y, buckets=1000)
    assert len(tt) == 2003 and np.all(np.diff(tt) > 0)
    assert np.nanmax(yy) == np.nanmax(y) and np.nanmin(yy) == np.nanmin(y)
    short = np.arange(3000.0)
    assert envelope(short, short, buckets=2000)[0] is short
