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
    from orchestrator.results.figures import envelope

    t = np.arange(100_003) * 0.2
    y = np.sin(t / 7.0) + (t == 5000.0) * 3.0 - (t == 12345.6) * 2.0
    y[50_000:50_010] = np.nan
    tt, yy = envelope(t, y, buckets=1000)
    assert len(tt) == 2003 and np.all(np.diff(tt) > 0)
    assert np.nanmax(yy) == np.nanmax(y) and np.nanmin(yy) == np.nanmin(y)
    short = np.arange(3000.0)
    assert envelope(short, short, buckets=2000)[0] is short


def _close(a, b, where=""):
    """Equal, floats to rounding (sums taken a chunk at a time add in another order)."""
    if isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            _close(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{where}[{k}]")
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-9, nan_ok=True), where
    else:
        assert a == b, where


def test_the_evaluation_read_a_chunk_at_a_time_is_the_evaluation_of_the_whole_table(fmu_dir, tmp_path, small_chunks):
    """Claims, audits, the report's table, the limits, the demand not met, the economy and the
    figures' curves from a streamed run's files read 250 rows at a time (a 1,501-row run: joints
    inside the slew window, the high-pass filter's memory, a stretch of a limit) are those of the
    whole table at once."""
    from orchestrator.results.claims import claims_summary
    from orchestrator.results.demand import unmet_demand
    from orchestrator.results.economy import fuel_economy
    from orchestrator.results.evaluation import limits_hit
    from orchestrator.results.figures import FIGURE_COLUMNS, Envelope, _series, envelope
    from orchestrator.results.records import Records
    from orchestrator.results.thesis_table import table_values

    options = MasterOptions(step_s=0.2, stop_time_s=300.0, monitor=MONITORED, record_dir=tmp_path)
    rec = run_system(vehicle_system("udds"), fmu_dir, options).recorder
    rec.finish()
    steps, interval = Records(tmp_path / "steps.parquet"), Records(tmp_path / "timeseries.parquet")
    assert sum(1 for _ in steps.chunks()) >= 6  # 1,501 rows in row groups of at most 250
    whole_steps, whole_interval = rec.steps(), rec.frame()
    whole = claims_summary(whole_steps)
    _close(claims_summary(steps), whole)
    assert any(c["limit_active_s"] > 0 for c in whole["claims"])  # an enforced claim's saturation was met
    _close(table_values(steps), table_values(whole_steps))
    _close(limits_hit(interval), limits_hit(whole_interval))
    storages = ["battery.p_bat_w", "ultracapacitor.p_uc_w"]
    _close(
        unmet_demand(interval, "ultracapacitor.v_bus_v", storages),
        unmet_demand(whole_interval, "ultracapacitor.v_bus_v", storages),
    )
    _close(
        fuel_economy(steps, interval, whole["first_law_audit"]),
        fuel_economy(whole_steps, whole_interval, whole["first_law_audit"]),
    )
    curve = Envelope(len(interval), buckets=100)
    for chunk in interval.chunks(FIGURE_COLUMNS):
        new = chunk.frame.iloc[chunk.new]
        curve.add(new["time"].to_numpy(), _series(new)["bus"].to_numpy())
    at_once = envelope(whole_interval["time"].to_numpy(), whole_interval["ultracapacitor.v_bus_v"].to_numpy(), 100)
    np.testing.assert_array_equal(curve.points()[0], at_once[0])
    np.testing.assert_array_equal(curve.points()[1], at_once[1])


class _Split:
    """A table read as chunks joined at the given rows (each chunk after the first starts with the
    row the one before ended with, as :class:`~orchestrator.results.records.Records` reads a file)."""

    def __new__(cls, frame: pd.DataFrame, joints: list[int]):
        from orchestrator.results.records import Chunk, Records

        class Split(Records):
            def chunks(self, columns=None):
                edges = [0, *joints, len(frame) - 1]
                names = ["time", *(self.columns if columns is None else columns)]
                for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
                    rows = frame.iloc[a : b + 1][names].reset_index(drop=True)
                    yield Chunk(rows, k == 0, k == len(edges) - 2)

        return Split(frame)


def test_unmet_demand_across_the_joint_of_two_chunks_is_one_stretch():
    """A stretch of demand not met that runs over the joint of two chunks is one interval, its
    time and energy counted once."""
    from orchestrator.results.demand import unmet_demand

    t = np.arange(10.0)
    demanded = np.where((t >= 3) & (t <= 6), 1000.0, 0.0)
    frame = pd.DataFrame(
        {"time": t, "drive_cycle.p_load_w": demanded, "drive_cycle.i_load_a": 0.0, "ultracapacitor.v_bus_v": 300.0}
    )
    whole = unmet_demand(frame, "ultracapacitor.v_bus_v", [])
    assert whole["intervals"] == [[3.0, 7.0]] and whole["duration_s"] == 4.0
    assert unmet_demand(_Split(frame, [5]), "ultracapacitor.v_bus_v", []) == whole
    assert unmet_demand(_Split(frame, [2, 3, 6, 7]), "ultracapacitor.v_bus_v", []) == whole


def test_the_slew_and_the_fast_load_share_over_joints_are_those_of_the_whole_table():
    """The stack's steepest second straddles a joint, and the high-pass filters run on over every
    joint: read in chunks, the same slew at the same time and the same share to rounding."""
    from orchestrator.results.claims import fast_load_share, fc_power_slew

    rng = np.random.default_rng(7)
    t = np.arange(400) * 0.05
    p_fc = np.cumsum(rng.normal(0.0, 5.0, len(t)))
    p_fc[200:] += 3000.0  # the steepest second starts 0.5 s before the joint at row 210
    frame = pd.DataFrame(
        {
            "time": t,
            "fuel_cell.p_fc_w": p_fc,
            "drive_cycle.p_load_w": rng.normal(0.0, 1e3, len(t)),
            "ultracapacitor.v_bus_v": 300.0 + rng.normal(0.0, 1.0, len(t)),
            "ultracapacitor.i_uc_a": rng.normal(0.0, 3.0, len(t)),
        }
    )
    whole_slew, whole_share = fc_power_slew(frame), fast_load_share(frame)
    assert whole_slew[0] > 2900.0 and 10.0 <= whole_slew[1] <= 11.0
    for joints in ([210], [195, 203, 211], list(range(7, 400, 13))):
        assert fc_power_slew(_Split(frame, joints)) == whole_slew
        assert fast_load_share(_Split(frame, joints)) == pytest.approx(whole_share, rel=1e-12)
