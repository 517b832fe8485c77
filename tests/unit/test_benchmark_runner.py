"""The benchmark runner: each benchmark's printed text and its figures as JSON beside it, with the
machine calibration; an index of what ran and how it ended."""

import importlib.util
import json
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _runner():
    spec = importlib.util.spec_from_file_location("bench_runner", BENCHMARKS / "run.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_each_benchmark_writes_its_text_and_its_figures_beside_it(tmp_path, monkeypatch):
    folder = tmp_path / "benchmarks"
    folder.mkdir()
    (folder / "record.py").write_text((BENCHMARKS / "record.py").read_text())
    (folder / "bench_tiny.py").write_text(
        "import sys\nfrom record import figure\nprint('tiny', sys.argv[1:])\nfigure('answer', 42.0, 's', note='x')\n"
    )
    (folder / "bench_broken.py").write_text("raise SystemExit(3)\n")
    runner = _runner()
    monkeypatch.setattr(runner, "HERE", folder)
    monkeypatch.setattr(sys, "argv", ["run.py"])
    code = runner.main(["tiny", "broken", "--out", str(tmp_path / "out"), "--", "--repeats", "1"])
    assert code == 1  # the broken one fails, and says so
    out = tmp_path / "out"
    assert "tiny ['--repeats', '1']" in (out / "tiny.txt").read_text()
    record = json.loads((out / "tiny.json").read_text())
    assert record["figures"] == [{"figure": "answer", "value": 42.0, "unit": "s", "note": "x"}]
    assert record["calibration_s"] > 0 and record["cores"] >= 1 and record["step_s"] > 0
    index = {i["benchmark"]: i for i in json.loads((out / "index.json").read_text())}
    assert index["tiny"]["exit_status"] == 0 and index["tiny"]["figures"] == "tiny.json"
    assert index["broken"]["exit_status"] == 3 and index["broken"]["figures"] is None


def test_every_benchmark_records_its_figures():
    for script in BENCHMARKS.glob("bench_*.py"):
        text = script.read_text()
        assert "from record import" in text or "import record" in text, script.name
