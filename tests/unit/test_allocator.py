"""The process's freed-memory policies: a run's evaluation gives freed memory back (Arrow on the
system allocator, glibc's mmap threshold fixed), the dynamic programme keeps it."""

import subprocess
import sys


def test_a_run_gives_freed_memory_back_and_arrow_leaves_its_own_pool():
    code = (
        "import pyarrow as pa\n"
        "from orchestrator.allocator import return_freed_memory\n"
        "return_freed_memory()\n"
        "print(pa.default_memory_pool().backend_name)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "system"


def test_the_run_command_chooses_that_policy_and_a_library_call_leaves_the_process_alone(tmp_path):
    """``python -m orchestrator run`` gives freed memory back; ``run_vehicle`` called from a
    user's own process does not change that process's allocators."""
    import os

    env = {**os.environ, "FCHEV_CYCLE_PATH": str(tmp_path)}
    probe = (
        "import sys, pyarrow as pa\n"
        "import orchestrator.run as run\n"
        "original = run.run_vehicle\n"
        "def spy(*a, **k):\n"
        "    print('pool', pa.default_memory_pool().backend_name, file=sys.stderr)\n"
        "    raise SystemExit(0)\n"
        "run.run_vehicle = spy\n"
        "from orchestrator.cli import main\n"
        "main(['run', '--cycle', 'udds', '--stop-time', '1', '--out', sys.argv[1]])\n"
    )
    done = subprocess.run([sys.executable, "-c", probe, str(tmp_path / "out")], capture_output=True, text=True, env=env)
    assert "pool system" in done.stderr, done.stderr
    library = "import pyarrow as pa, orchestrator.run\nprint(pa.default_memory_pool().backend_name)\n"
    out = subprocess.run([sys.executable, "-c", library], capture_output=True, text=True, check=True).stdout
    assert out.strip() != "system"
