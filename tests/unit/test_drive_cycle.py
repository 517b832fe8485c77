"""Drive cycles: statistics against thesis Table IV-1, the FTP composite, the readers' errors."""

import numpy as np
import pytest

from components.drive_cycle import (
    MPH_MPS,
    CycleError,
    DriveCycle,
    ftp_from_udds,
    load_cycle,
    read_cycle_file,
    read_epa_txt,
)

# Table IV-1, as printed: (value, digits printed); None digits = exact
TABLE_IV_1 = {
    "udds": dict(
        duration_s=(1369, None),
        distance_mi=(7.45, 2),
        max_speed_mph=(56.7, 1),
        average_speed_mph=(19.58, 2),
        max_accel_ftps2=(4.84, 2),
        max_decel_ftps2=(-4.84, 2),
        idle_time_s=(259, None),
        stops=(17, None),
    ),
    "ftp": dict(
        duration_s=(2477, None),
        distance_mi=(11.04, 2),
        max_speed_mph=(56.7, 1),
        average_speed_mph=(16.04, 2),
        max_accel_ftps2=(4.84, 2),
        max_decel_ftps2=(-4.84, 2),
        idle_time_s=(360, None),
        stops=(22, None),
    ),
    "occ": dict(
        duration_s=(1909, None),
        distance_mi=(6.54, 2),
        max_speed_mph=(40.63, 2),
        average_speed_mph=(12.33, 2),
        max_accel_ftps2=(5.95, 2),
        max_decel_ftps2=(-7.52, 2),
        idle_time_s=(407, None),
        stops=(31, None),
    ),
}


@pytest.fixture(scope="module")
def cycles(shared_dir):
    return {
        "udds": load_cycle("udds"),
        "ftp": load_cycle("ftp"),
        "occ": load_cycle(shared_dir / "cycles" / "CYC_OCC.mat"),
    }


@pytest.mark.parametrize("name", list(TABLE_IV_1))
def test_statistics_equal_table_iv_1(cycles, name):
    stats = cycles[name].statistics().as_dict()
    for key, (value, digits) in TABLE_IV_1[name].items():
        measured = stats[key] if digits is None else round(stats[key], digits)
        assert measured == value, f"{name} {key}: {stats[key]} vs {value}"


def test_shipped_udds_equals_epa_and_advisor_files(shared_dir):
    ours = load_cycle("udds")
    for path in (shared_dir / "cycles" / "uddscol.txt", shared_dir / "cycles" / "CYC_UDDS.mat"):
        theirs = read_cycle_file(path)
        assert np.array_equal(theirs.time_s, ours.time_s)
        assert np.max(np.abs(np.subtract(theirs.speed_mps, ours.speed_mps))) / MPH_MPS < 1e-3


def test_ftp_is_epa_ftpcol_with_the_soak_inserted(shared_dir):
    ftp = load_cycle("ftp")
    epa = read_epa_txt(shared_dir / "cycles" / "ftpcol.txt")
    assert len(epa.time_s) == 1875 and len(ftp.time_s) == 2478
    without_soak = np.concatenate([ftp.speed_mps[:1370], ftp.speed_mps[1973:]])
    assert np.max(np.abs(without_soak - epa.speed_mps)) / MPH_MPS < 1e-3
    assert not any(ftp.speed_mps[1370:1973])
    assert not any(ftp.key_on[1373:1974]) and all(ftp.key_on[:1373]) and all(ftp.key_on[1974:])


def test_occ_by_name_is_found_on_the_search_path(shared_dir, monkeypatch):
    monkeypatch.setenv("FCHEV_CYCLE_PATH", str(shared_dir / "cycles"))
    assert load_cycle("occ").duration_s == 1909


def test_occ_ships_with_the_package_and_equals_advisors_file(monkeypatch, tmp_path, shared_dir):
    """cycles/occ.csv is ADVISOR's CYC_OCC.mat converted: equal sample for sample, found without
    FCHEV_CYCLE_PATH, with its statistics of thesis Table IV-1."""
    monkeypatch.setenv("FCHEV_CYCLE_PATH", str(tmp_path))
    shipped = load_cycle("occ")
    assert shipped.source.endswith("occ.csv")
    original = read_cycle_file(shared_dir / "cycles" / "CYC_OCC.mat")
    np.testing.assert_array_equal(shipped.time_s, original.time_s)
    np.testing.assert_array_equal(shipped.speed_mps, original.speed_mps)
    stats = shipped.statistics()
    assert (stats.duration_s, stats.stops, stats.idle_time_s) == (1909.0, 31, 407.0)
    assert stats.distance_mi == pytest.approx(6.54, abs=0.005)


def test_a_named_cycle_missing_says_where_it_was_looked_for(monkeypatch, tmp_path):
    import components.drive_cycle as dc

    monkeypatch.setattr(dc, "cycle_search_path", lambda extra=None: [tmp_path])
    with pytest.raises(CycleError, match="occ.csv or CYC_OCC.mat not found in .*reinstall"):
        load_cycle("occ")


def test_a_load_trace_draws_its_power_from_the_bus(tmp_path):
    from components.vehicle import interval_power_w, load_vehicle

    path = tmp_path / "steps.csv"
    path.write_text("time_s,p_load_w\n0,2100\n60,5100\n120,2100\n")
    trace = read_cycle_file(path)
    assert trace.load_w == (2100.0, 5100.0, 2100.0) and not any(trace.speed_mps)
    assert interval_power_w(trace, load_vehicle()) == [2100.0, 5100.0]


def test_unknown_cycle_lists_the_known_ones_and_how_to_pass_a_file():
    with pytest.raises(CycleError) as err:
        load_cycle("nedc")
    assert "udds, ftp, occ" in str(err.value) and "path of a cycle file" in str(err.value)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(CycleError, match="does not exist"):
        load_cycle(tmp_path / "nope.csv")


def _csv(tmp_path, text):
    path = tmp_path / "c.csv"
    path.write_text(text)
    return path


def test_csv_units_are_read_from_the_header(tmp_path):
    kmh = load_cycle(_csv(tmp_path, "time_s,speed_kmh\n0,0\n1,36\n"))
    assert kmh.speed_mps[1] == pytest.approx(10.0)
    mph = load_cycle(_csv(tmp_path, "# comment\ntime_s,speed_mph\n0,0\n1,10\n"))
    assert mph.speed_mps[1] == pytest.approx(4.4704)


@pytest.mark.parametrize(
    "text, message",
    [
        ("t,speed_mps\n0,0\n1,1\n", "no 'time_s' column"),
        ("time_s,speed_fps\n0,0\n1,1\n", "unknown speed unit"),
        ("time_s\n0\n1\n", "exactly one speed column"),
        ("time_s,speed_mps,speed_kmh\n0,0,0\n1,1,1\n", "exactly one speed column"),
        ("time_s,speed_mps\n0,0\n0,1\n", "duplicated"),
        ("time_s,speed_mps\n0,0\n2,1\n1,1\n", "not increasing"),
        ("time_s,speed_mps\n0,0\n1,-1\n", "not a finite, non-negative"),
        ("time_s,speed_mps\n0,0\n1,nan\n", "not a finite, non-negative"),
        ("time_s,speed_mps\n0,0\n1,abc\n", "unreadable number"),
        ("time_s,speed_mps\n0,0\n", "at least two samples"),
    ],
)
def test_bad_csv_cycles_are_rejected_clearly(tmp_path, text, message):
    with pytest.raises(CycleError, match=message):
        load_cycle(_csv(tmp_path, text))


def test_mat_file_without_cyc_mph_is_rejected(tmp_path):
    from scipy.io import savemat

    path = tmp_path / "x.mat"
    savemat(path, {"speed": np.zeros((3, 2))})
    with pytest.raises(CycleError, match="no variable 'cyc_mph'"):
        load_cycle(path)


def test_ftp_needs_the_1hz_udds():
    short = DriveCycle("x", np.arange(10.0), np.zeros(10))
    with pytest.raises(CycleError, match="1370 samples"):
        ftp_from_udds(short)


@pytest.mark.parametrize(
    "name, duration_s, distance_km, max_kmh",
    [
        ("wltc3b", 1800.0, 23.266, 131.3),  # UN GTR No. 15, class 3b
        ("us06", 600.0, 8.01 * 1.609344, 80.3 * 1.609344),  # EPA
        ("hwfet", 765.0, 10.26 * 1.609344, 59.9 * 1.609344),  # EPA
    ],
)
def test_the_shipped_cycles_have_their_published_statistics(name, duration_s, distance_km, max_kmh):
    stats = load_cycle(name).statistics()
    assert stats.duration_s == duration_s
    assert stats.distance_mi * 1.609344 == pytest.approx(distance_km, rel=1e-3)
    assert stats.max_speed_mph * 1.609344 == pytest.approx(max_kmh, abs=0.1)
