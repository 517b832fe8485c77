"""The main run's path through the package's files (``tools/call_path.py``): one way through, each
file visited at most once on the way down and once on the way back, no file entered again while
it is on the stack below."""

from __future__ import annotations

import sys
from pathlib import Path

TOOLS = Path(__file__).resolve().parents[2] / "tools"


def test_the_main_run_goes_one_way_through(fmu_dir, tmp_path):
    sys.path.insert(0, str(TOOLS))
    try:
        import call_path
    finally:
        sys.path.remove(str(TOOLS))
    argv = ["run", "--cycle", "udds", "--stop-time", "1", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "run")]
    result = call_path.trace(argv)
    assert result["exit"] == 0
    rooms = result["rooms"]
    # the path is the real one: the command, the case, the master, the records and the evaluation
    for room in (
        "orchestrator/cli.py",
        "orchestrator/case.py",
        "orchestrator/masters/master.py",
        "orchestrator/results/recorder.py",
        "orchestrator/results/evaluation.py",
        "orchestrator/results/claims.py",
        "orchestrator/results/report.py",
    ):
        assert room in rooms, (room, sorted(rooms))
    assert call_path.one_way_through(result) == []


def test_the_path_check_sees_a_room_visited_twice_on_the_way_back():
    sys.path.insert(0, str(TOOLS))
    try:
        import call_path
    finally:
        sys.path.remove(str(TOOLS))
    twice = {"phases": {"a.py": {"down": 1, "back": 2, "through": 0}}, "reentries": {}}
    assert call_path.one_way_through(twice) == ["a.py: 1 visits down, 2 back"]
    through = {"phases": {"run.py": {"down": 0, "back": 0, "through": 1}}, "reentries": {("a.py", "b.py", "a.py"): 1}}
    assert call_path.one_way_through(through) == ["a.py -> b.py -> a.py"]
