"""Scratch folders a killed process leaves are removed by the next one, and nothing else is."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile

import pytest

from orchestrator import scratch

KILLED = """
import os, signal, sys
from orchestrator.scratch import scratch_folder
folder = scratch_folder("x_ssp")
(folder / "fmu.bin").write_bytes(bytes(1000))
print(folder, flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.fixture
def tmpdir_here(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    return tmp_path


def test_a_killed_processs_folder_is_removed_by_the_next_and_nothing_else(tmpdir_here):
    proc = subprocess.run([sys.executable, "-c", KILLED], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    left = tmpdir_here / f"fchev-cosim-{os.getuid()}"
    killed = left / os.path.basename(proc.stdout.strip())
    assert killed.is_dir()  # SIGKILL: no exit handler ran
    mine = scratch.scratch_folder("running")  # this process's: kept by the sweep of the next one
    (left / "notes.txt").write_text("not a scratch folder")
    (left / "12345678901-no-such-process").write_text("a file, not a folder")
    (tmpdir_here / "other_tool_folder").mkdir()
    second = scratch.scratch_folder("next")
    assert not killed.exists()
    assert mine.is_dir() and second.is_dir()
    assert (left / "notes.txt").is_file() and (left / "12345678901-no-such-process").is_file()
    assert (tmpdir_here / "other_tool_folder").is_dir()
    scratch.remove(mine)
    scratch.remove(second)
    assert not mine.exists() and not second.exists()


def test_a_folder_of_a_running_process_is_kept(tmpdir_here):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        base = tmpdir_here / f"fchev-cosim-{os.getuid()}"
        base.mkdir(mode=0o700)
        alive = base / f"{sleeper.pid}-x_ssp-abc"
        alive.mkdir()
        assert scratch.sweep(base) == []
        assert alive.is_dir()
    finally:
        sleeper.kill()
        sleeper.wait()
    assert scratch.sweep(base) == [alive]
