"""The path of one command through the package's files, measured.

    python tools/call_path.py run --cycle udds --stop-time 5 --out /tmp/path-run

A *visit* is control entering one of the project's files from another and staying there until
the call that entered returns. A visit that calls on into other project files is a room of the
path (a lookup that calls nothing, such as a role or a record column, is not). The tool prints
the path's rooms in the order first entered with how many visits each had, outside the
simulation itself (the master's loop and the physics it steps), and every time a file was entered
again while it was still on the stack below (a call that climbs back up). One way through: each
room visited at most once on the way down (before the simulation) and once on the way back (after
it), no re-entry; a room that holds the simulation (the command, the run) goes through once.

Two kinds of call are not the path: the construction of the command line's parser (every command
module registers its options, whichever command runs), shown as one count, and the calls a
generic helper makes back into what it was handed (:data:`GENERIC`: a root finder calls the
function it solves, the table reader constructs the dataclass it was given), which continue the
visit of the file that handed them down.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROJECT = (ROOT / "orchestrator", ROOT / "src" / "components")
SIMULATION = {"orchestrator/masters/master.py"}
"""Below this file the calls are the simulation (the master's loop and the FMUs it steps)."""
SIMULATION_ENTRY = ("orchestrator/masters/master.py", "run_system")
"""The call that simulates: a visit that ends before it starts is on the way down, one that
starts after it returned on the way back, one that holds it goes through."""
GENERIC = {"src/components/numerics.py", "src/components/parameters.py"}
"""Helpers that call what they are given (a function to solve, a dataclass to build)."""
PARSER = ("orchestrator/cli.py", "build_parser")
"""The command line's construction: every command registers its options."""


def _project_file(filename: str) -> str | None:
    path = Path(filename)
    for base in PROJECT:
        if path.is_relative_to(base):
            return str(path.relative_to(ROOT))
    return None


def trace(argv: list[str]) -> dict:
    from orchestrator.cli import main

    frames: list[tuple[str | None, bool]] = []  # per Python frame: its project file, whether it began a visit
    visits: list[dict] = []  # the open visits, innermost last
    rooms: dict[str, int] = {}
    callers: dict[str, list[str]] = {}  # per room, the file and function each visit came from
    reentries: dict[tuple[str, ...], int] = {}
    importing = [0]  # module bodies running (imports) are not the command's path
    parsing = [0]  # frames of the parser's construction open
    registered: set[str] = set()  # the command modules that registered their options
    simulation = {"started": False, "done": False}
    phases: dict[str, dict[str, int]] = {}  # per room: visits down, back and through

    def profile(frame, event, _arg):
        if event == "call":
            here = _project_file(frame.f_code.co_filename)
            if frame.f_code.co_name == "<module>":
                importing[0] += 1
                here = None
            if (here, frame.f_code.co_name) == PARSER or parsing[0]:
                parsing[0] += 1
                if frame.f_code.co_name == "register" and here:
                    registered.add(here)
                here = None
            begins = False
            files = [v["file"] for v in visits]
            callback = bool(files) and files[-1] in GENERIC and here != files[-1]
            if here is not None and not importing[0] and not callback:
                if not files or files[-1] != here:
                    if here in files:
                        key = (*files[files.index(here) :], here)
                        reentries[key] = reentries.get(key, 0) + 1
                    if visits:
                        visits[-1]["calls"] = True
                    inside = bool(SIMULATION.intersection(files))
                    entry = (here, frame.f_code.co_name) == SIMULATION_ENTRY and not inside
                    if entry:
                        simulation["started"] = True
                    parent = f"{files[-1]}:{frame.f_back.f_code.co_name}" if files else "-"
                    visits.append(
                        {
                            "file": here,
                            "calls": False,
                            "inside": inside,
                            "from": parent,
                            "function": frame.f_code.co_name,
                            "after": simulation["done"],
                            "entry": entry,
                        }
                    )
                    begins = True
            frames.append((here, begins))
        elif event == "return" and frames:
            _, began = frames.pop()
            if frame.f_code.co_name == "<module>":
                importing[0] -= 1
            if parsing[0]:
                parsing[0] -= 1
            if began:
                visit = visits.pop()
                if visit["entry"]:
                    simulation["done"] = True
                if visit["calls"] and not visit["inside"]:
                    rooms[visit["file"]] = rooms.get(visit["file"], 0) + 1
                    phase = "back" if visit["after"] else ("through" if simulation["done"] else "down")
                    counts = phases.setdefault(visit["file"], {"down": 0, "back": 0, "through": 0})
                    counts[phase] += 1
                    callers.setdefault(visit["file"], []).append(f"{visit['function']} from {visit['from']}")

    os.register_at_fork(after_in_child=lambda: sys.setprofile(None))  # a forked child (the figures) is not the path
    sys.setprofile(profile)
    try:
        code = main(argv)
    finally:
        sys.setprofile(None)
    return {
        "exit": code,
        "rooms": rooms,
        "phases": phases,
        "reentries": reentries,
        "callers": callers,
        "registered": len(registered),
    }


def one_way_through(result: dict) -> list[str]:
    """The rooms visited more than once down or more than once back (a visit through counts as
    both), and the re-entries: empty when the path is one way through."""
    faults = []
    for path, c in result["phases"].items():
        down, back = c["down"] + c["through"], c["back"] + c["through"]
        if down > 1 or back > 1:
            faults.append(f"{path}: {down} visits down, {back} back")
    return faults + [" -> ".join(path) for path in result["reentries"]]


def main() -> int:
    result = trace(sys.argv[1:])
    rooms = result["rooms"]
    print(f"the command line's parser: {result['registered']} command modules registered their options")
    print(f"{len(rooms)} rooms on the path, {sum(rooms.values())} visits (rooms visited more than once first):")
    for path, count in sorted(rooms.items(), key=lambda kv: -kv[1]):
        c = result["phases"][path]
        print(f"  {count:>4} x  {path}  (down {c['down']}, through {c['through']}, back {c['back']})")
        if count > 1:
            for where in result["callers"][path]:
                print(f"           {where}")
    print(f"{len(result['reentries'])} re-entries (a file entered again while it is on the stack below):")
    for path, count in sorted(result["reentries"].items(), key=lambda kv: -kv[1]):
        print(f"  {count:>7} x  {' -> '.join(path)}")
    faults = one_way_through(result)
    print("one way through" if not faults else "not one way through:\n  " + "\n  ".join(faults))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
