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


def test_the_run_command_chooses_that_policy_before_it_forks_the_figure_drawer():
    import inspect

    from orchestrator import run

    source = inspect.getsource(run.run_vehicle)
    assert source.index("return_freed_memory()") < source.index("FigureDrawer(")
