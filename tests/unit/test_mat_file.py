"""The MATLAB file written a column and a chunk at a time is the file scipy.io.savemat writes for
the same table (byte for byte after the descriptive header), and loads back as the same arrays."""

import numpy as np
import pandas as pd
import pytest
from scipy.io import loadmat, savemat

from orchestrator.results.mat_file import write_mat
from orchestrator.results.records import Records


def _table(n: int) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    data = {"time": np.arange(n) * 0.05}
    for column in ("battery.soc", "battery.v_bat_v", "ultracapacitor.v_bus_v", "converters.a_rather_long_field_name_x"):
        data[column] = rng.normal(size=n)
    data["battery.soc"][n // 3] = np.nan
    return pd.DataFrame(data)


class _InChunks(Records):
    """The table's columns given in pieces of 7, 1, 32 and the rest rows, as a file's row groups
    would give them."""

    def column_parts(self, column):
        values = self.source[column].to_numpy()
        for a, b in ((0, 7), (7, 8), (8, 40), (40, len(values))):
            yield values[a:b]


@pytest.mark.parametrize("n", [1, 2, 100])
def test_the_file_is_savemats_for_the_same_table(tmp_path, n):
    frame = _table(n)
    records = _InChunks(frame) if n > 40 else Records(frame)
    write_mat(records, tmp_path / "ours.mat")
    variables = {"time": frame["time"].to_numpy()}
    for column in frame.columns[1:]:
        instance, _, field = column.partition(".")
        variables.setdefault(instance, {})[field] = frame[column].to_numpy()
    savemat(tmp_path / "scipy.mat", variables, long_field_names=True, do_compression=True)
    ours, theirs = (tmp_path / "ours.mat").read_bytes(), (tmp_path / "scipy.mat").read_bytes()
    assert ours[116:] == theirs[116:]  # after the descriptive text (scipy writes its creation date)
    loaded = loadmat(tmp_path / "ours.mat")
    np.testing.assert_array_equal(loaded["time"], frame["time"].to_numpy()[None, :])
    np.testing.assert_array_equal(loaded["battery"]["soc"][0, 0], frame["battery.soc"].to_numpy()[None, :])


def test_a_name_matlab_cannot_take_is_refused(tmp_path):
    frame = pd.DataFrame({"time": [0.0, 1.0], "battery.state-of-charge": [0.7, 0.7]})
    with pytest.raises(ValueError, match="'state-of-charge' is not a MATLAB name"):
        write_mat(frame, tmp_path / "x.mat")
