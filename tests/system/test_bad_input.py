"""Bad input, one row each: the command line answers with a named error (exit status 1 or 2, the
text below on stderr), never a traceback, and loses nothing (no output folder half written, an
existing one untouched).

Each row runs the command in this process through ``orchestrator.cli.main``; every one fails before
any simulating starts, so the table is quick.
"""

from __future__ import annotations

import contextlib
import io
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from orchestrator import cli
from orchestrator.commands import options
from orchestrator.exchange.ssp import write_ssp
from orchestrator.system import vehicle_system

OLD_REPORT = "# an earlier run's report\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory, fmu_dir):
    """Bad input files, made once."""
    root = tmp_path_factory.mktemp("bad_input")

    def text(name: str, content: str) -> str:
        path = root / name
        path.write_text(content)
        return str(path)

    ssp = write_ssp(vehicle_system(), fmu_dir, root / "good.ssp", 0.2, 20.0)
    with zipfile.ZipFile(ssp) as archive:
        entries = {i.filename: archive.read(i.filename) for i in archive.infolist()}

    def ssp_variant(name: str, change) -> str:
        out = root / name
        with zipfile.ZipFile(out, "w") as archive:
            for entry, data in change(dict(entries)).items():
                archive.writestr(entry, data)
        return str(out)

    def zero_step(e):
        e["SystemStructure.ssd"] = e["SystemStructure.ssd"].replace(b'baseStepSize="0.2"', b'baseStepSize="0"')
        return e

    def corrupt_fmu(e):
        e["resources/Battery.fmu"] = b"not a zip file"
        return e

    def unknown_parameter(e):  # the binding's value names a parameter the FMU does not have
        head, _, tail = e["SystemStructure.ssd"].rpartition(b'name="soc_init"')
        e["SystemStructure.ssd"] = head + b'name="soc_initial"' + tail
        return e

    def unknown_connector(e):  # a connector the FMU does not have
        e["SystemStructure.ssd"] = e["SystemStructure.ssd"].replace(b'name="soc_init"', b'name="soc_start"', 1)
        return e

    def no_stop(e):
        e["SystemStructure.ssd"] = e["SystemStructure.ssd"].replace(b' stopTime="20.0"', b"")
        return e

    def bound_to(source: str, content: bytes | None):
        """The first component's parameters read from ``source`` instead of its inline values."""

        def change(e):
            ssd = e["SystemStructure.ssd"]
            start = ssd.index(b"<ssd:ParameterBinding>")
            end = ssd.index(b"</ssd:ParameterBinding>", start) + len(b"</ssd:ParameterBinding>")
            e["SystemStructure.ssd"] = ssd[:start] + f'<ssd:ParameterBinding source="{source}" />'.encode() + ssd[end:]
            if content is not None:
                e["resources/bound.ssv"] = content
            return e

        return change

    def entities(e):
        declaration = b'<!DOCTYPE x [<!ENTITY a "aaaaaaaaaa">]>\n'
        e["SystemStructure.ssd"] = e["SystemStructure.ssd"].replace(
            b"<ssd:SystemStructureDescription", declaration + b"<ssd:SystemStructureDescription", 1
        )
        return e

    def truncated_ssd(e):
        e["SystemStructure.ssd"] = e["SystemStructure.ssd"][:5000]
        return e

    def fmu_outside(e):
        e["SystemStructure.ssd"] = e["SystemStructure.ssd"].replace(
            b'source="resources/EMS.fmu"', b'source="../../EMS.fmu"'
        )
        return e

    def fmu_without(member: str):
        def change(e):
            with zipfile.ZipFile(io.BytesIO(e["resources/Battery.fmu"])) as fmu:
                kept = {i.filename: fmu.read(i.filename) for i in fmu.infolist() if not i.filename.startswith(member)}
            buffer = io.BytesIO()
            with zipfile.ZipFile(buffer, "w") as fmu:
                for name, data in kept.items():
                    fmu.writestr(name, data)
            e["resources/Battery.fmu"] = buffer.getvalue()
            return e

        return change

    def late_start(e):
        e["SystemStructure.ssd"] = e["SystemStructure.ssd"].replace(b'startTime="0.0"', b'startTime="5.0"')
        return e

    def mapping(e):
        e["SystemStructure.ssd"] = e["SystemStructure.ssd"].replace(
            b"<ssd:ParameterBinding>", b'<ssd:ParameterBinding><ssd:ParameterMapping source="resources/map.ssm" />', 1
        )
        return e

    import json

    import numpy as np
    from scipy.io import savemat

    def mat(name: str, table) -> str:
        savemat(root / name, {"cyc_mph": table})
        return str(root / name)

    network = json.loads((Path(__file__).parents[2] / "src" / "components" / "data" / "ann_ems.json").read_text())

    def ann(name: str, **changes) -> str:
        (root / name).write_text(json.dumps({**network, **changes}))
        return str(root / name)

    import shutil

    corrupt_dir = root / "corrupt_fmus"
    shutil.copytree(fmu_dir, corrupt_dir)  # the times kept: newer than the sources, so not rebuilt
    (corrupt_dir / "Battery.fmu").write_bytes(b"not an FMU")
    folder_dir = root / "folder_fmus"
    shutil.copytree(fmu_dir, folder_dir)
    (folder_dir / "EMS.fmu").unlink()
    (folder_dir / "EMS.fmu").mkdir()

    rules = (Path(__file__).parents[2] / "src" / "components" / "data" / "ems_fuzzy.toml").read_text()
    load_sets = "L = [400.0, 500.0, 1600.0, 1700.0]\nM = [1500.0, 1600.0, 4250.0, 5000.0]\nH = [3500.0, 4250.0, 12000.0"

    def rules_file(name: str, old: str, new: str) -> str:
        assert old in rules
        return text(name, rules.replace(old, new, 1))

    repository = root / "a_repository"
    (repository / ".git").mkdir(parents=True)
    (repository / "notes.txt").write_text("mine")
    existing = root / "existing"
    existing.mkdir()
    (existing / "report.md").write_text(OLD_REPORT)
    return {
        "late_start": text("late.csv", "time_s,speed_mps\n10,0\n11,3\n12,0\n"),
        "decreasing": text("decreasing.csv", "time_s,speed_mps\n0,0\n2,3\n1,0\n"),
        "negative": text("negative.csv", "time_s,speed_mps\n0,0\n1,-3\n2,0\n"),
        "bad_columns": text("columns.csv", "t,v\n0,0\n1,3\n"),
        "too_fast": text("too_fast.csv", "time_s,speed_mps\n0,0\n10,50\n20,100000\n30,0\n"),
        "jump": text("jump.csv", "time_s,speed_mps\n0,0\n1,30\n2,0\n"),
        "empty_cycle": text("empty.csv", "time_s,speed_mps\n"),
        "not_zip": text("not.ssp", "this is not an SSP"),
        "zero_step": ssp_variant("zero_step.ssp", zero_step),
        "corrupt_fmu": ssp_variant("corrupt.ssp", corrupt_fmu),
        "unknown_parameter": ssp_variant("unknown.ssp", unknown_parameter),
        "unknown_connector": ssp_variant("connector.ssp", unknown_connector),
        "no_stop": ssp_variant("no_stop.ssp", no_stop),
        "good_ssp": str(ssp),
        "rules_unordered": rules_file(
            "unordered.toml", load_sets, load_sets.replace("500.0, 1600.0", "1600.0, 500.0", 1)
        ),
        "rules_empty": rules_file("no_rules.toml", rules[rules.index("table = [") :], "table = []\n"),
        "rules_gap": rules_file("gap.toml", load_sets, load_sets.replace("L = [400.0, 500.0", "L = [800.0, 900.0")),
        "rules_beyond": rules_file("beyond.toml", "H = [0.85, 0.85, 1.0, 1.0]", "H = [0.85, 0.85, 1.5, 1.5]"),
        "corrupt_fmu_dir": str(corrupt_dir),
        "folder_fmu_dir": str(folder_dir),
        "wide_field": text("wide.csv", "time_s,speed_mps\n0,0\n1," + "1" * 200_000 + "\n2,0\n"),
        "complex_mat": mat("complex.mat", np.array([[0, 0], [1, 3 + 2j], [2, 0]])),
        "text_mat": mat("text.mat", np.array(["ab", "cd"])),
        "transposed_mat": mat("transposed.mat", np.array([[0.0, 1.0, 2.0], [0.0, 3.0, 0.0]])),
        "ann_unknown_key": ann("ann_unknown.json", unexpected=1),
        "ann_other_scaling": ann("ann_scaling.json", scaling={"soc": [0, 1], "p_load_w": [-1, 1], "p_fc_w": [0, 1]}),
        "malformed_ssv": ssp_variant(
            "malformed_ssv.ssp", bound_to("resources/bound.ssv", b"<ssv:ParameterSet><unclosed></ssv:ParameterSet>")
        ),
        "missing_ssv": ssp_variant("missing_ssv.ssp", bound_to("resources/none.ssv", None)),
        "ssv_outside": ssp_variant("ssv_outside.ssp", bound_to("../../../etc/passwd", None)),
        "not_a_parameter_set": ssp_variant("not_a_set.ssp", bound_to("resources/bound.ssv", b"<other/>")),
        "entities": ssp_variant("entities.ssp", entities),
        "truncated_ssd": ssp_variant("truncated.ssp", truncated_ssd),
        "fmu_outside": ssp_variant("fmu_outside.ssp", fmu_outside),
        "no_model_description": ssp_variant("no_md.ssp", fmu_without("modelDescription.xml")),
        "no_binaries": ssp_variant("no_binaries.ssp", fmu_without("binaries/")),
        "late_start_ssp": ssp_variant("late_start.ssp", late_start),
        "mapping": ssp_variant("mapping.ssp", mapping),
        "a_file": text("a_file.txt", "x"),
        "thesis_network": str(Path(__file__).parents[2] / "src" / "components" / "data" / "ann_ems_thesis.json"),
        "existing": str(existing),
        "repository": str(repository),
        "in_the_physics": str(Path(__file__).parents[2] / "src" / "components" / "run_output"),
        "missing": str(root / "missing.ssp"),
        "unwritable": "/proc/fchev/out",
        "dir": str(root),
    }


def fill(args: list[str], files: dict, out: Path) -> list[str]:
    """Each ``{name}`` in an argument replaced by that file (``{out}``: the output folder)."""
    import re

    return [re.sub(r"\{(\w+)\}", lambda m: str(out) if m[1] == "out" else files.get(m[1], m[0]), a) for a in args]


ROWS = [  # (command line, text the error must contain)
    # 1. output folders a tool owns: --replace only of its own, never a file, a repository or an unwritable place
    (["run", "--out", "{existing}", "--replace"], "holds files this tool did not write"),
    (["run", "--out", "{repository}", "--replace"], "it is a repository"),
    (["run", "--out", "{in_the_physics}"], "inside the physics package"),  # the next build would pack it
    (["run", "--out", "{existing}"], "is not empty"),
    (["run", "--out", "{a_file}"], "is a file, not a folder"),
    (["run", "--out", "{unwritable}"], "cannot create"),
    (["tune", "--battery-control", "pi", "--out", "{a_file}"], "is a file"),
    (["train-ann", "--out", "{unwritable}"], "cannot create"),
    (["controller-study", "--out", "{a_file}"], "is a file"),
    (["export-ssp", "--out", "{dir}"], "is a folder"),
    (["export-ssp", "--out", "/proc/fchev/vehicle.ssp"], "cannot write"),
    (["cross-check", "--out", "{a_file}"], "a_file.txt"),
    (["standalone", "--out", "{a_file}"], "a_file.txt"),
    # 2. sizes checked before work: steps, stop time, intervals, iterations, swarm and study sizes
    (["run", "--step", "0", "--out", "{out}"], "--step 0.0: the communication step must lie in (0, 1] s"),
    (["run", "--step", "-1", "--out", "{out}"], "--step -1.0: the communication step must lie in (0, 1] s"),
    (["run", "--step", "nan", "--out", "{out}"], "--step nan: the communication step must lie in (0, 1] s"),
    (["run", "--step", "2", "--out", "{out}"], "--step 2.0: the communication step must lie in (0, 1] s"),
    (["run", "--stop-time", "0", "--out", "{out}"], "must be finite and positive"),
    (["run", "--stop-time", "-5", "--out", "{out}"], "must be finite and positive"),
    (["run", "--stop-time", "inf", "--out", "{out}"], "must be finite and positive"),
    (["run", "--stop-time", "nan", "--out", "{out}"], "must be finite and positive"),
    (["run", "--stop-time", "1e8", "--out", "{out}"], "steps; the limit is"),
    (
        ["run", "--step", "1e-9", "--out", "{out}"],
        "steps; the limit is 2e+07 (hours of stepping): use a longer "
        "step or a shorter run (the stop time is the length of cycle 'udds'",
    ),
    (["run", "--step", "1e-9", "--stop-time", "100", "--out", "{out}"], "(the stop time is --stop-time)"),
    (["run", "--stop-time", "1e-9", "--out", "{out}"], "shorter than one step"),
    (["run", "--output-interval", "inf", "--out", "{out}"], "must be finite"),
    (["run", "--algebraic-iterations", "-1", "--out", "{out}"], "algebraic iterations -1: 0 to 100"),
    (["run", "--output-interval", "0.01", "--out", "{out}"], "shorter than the step"),
    (
        ["batch", "--cycles", "udds", "--step", "0", "--out", "{out}"],
        "--step 0.0: the communication step must lie in (0, 1] s",
    ),
    (["tune", "--battery-control", "pi", "--workers", "-1", "--out", "{out}"], "--workers -1: 0 (serially) or more"),
    (["tune", "--battery-control", "pi", "--particles", "0", "--out", "{out}"], "--particles 0: 1 to 10000"),
    (["tune", "--battery-control", "pi", "--iterations", "0", "--out", "{out}"], "--iterations 0: 1 to 10000"),
    (["tune", "--battery-control", "pi", "--stop-time", "-1", "--out", "{out}"], "a positive number of seconds"),
    (
        ["tune", "--battery-control", "pi", "--step", "0", "--out", "{out}"],
        "--step 0.0: the communication step must lie in (0, 1] s",
    ),
    (["train-ann", "--hidden", "0", "--out", "{out}"], "every layer needs at least one neuron"),
    (["train-ann", "--step", "0", "--out", "{out}"], "--step 0.0: the communication step must lie in (0, 1] s"),
    (["train-ann", "--soc-inits", "0.7", "1.5", "--out", "{out}"], "each a state of charge in (0, 1)"),
    (["train-ann", "--max-iterations", "0", "--out", "{out}"], "--max-iterations 0: at least 1"),
    (["controller-study", "--workers", "-1", "--out", "{out}"], "--workers -1: 0 (serially) or more"),
    (["controller-study", "--particles", "0", "--out", "{out}"], "--particles 0: 1 to 10000"),
    (["controller-study", "--seeds", "--out", "{out}"], "--seeds: expected at least one argument"),
    (["controller-study", "--tune-stop-time", "-5", "--out", "{out}"], "-5.0: a positive number of seconds"),
    (["controller-study", "--install", "/no/such/data", "--out", "{out}"], "--install /no/such/data: not an existing"),
    (["calibrate-flc", "--install", "/no/such/data", "--out", "{out}"], "--install /no/such/data: not an existing"),
    (["optimal-ems", "--workers", "-1", "--out", "{out}"], "--workers -1: 0 (serially) or more"),
    (["charge-sustaining", "--hours", "100", "--out", "{out}"], "--hours 100: more than 0 and at most 48"),
    (["tune-ecms", "--bracket", "0", "1"], "--bracket 0 1: two positive factors, the smaller first"),
    (["export-ssp", "--step", "0", "--out", "{out}.ssp"], "--step 0.0: the communication step must lie in (0, 1] s"),
    (["export-ssp", "--stop-time", "nan", "--out", "{out}.ssp"], "--stop-time nan: a finite time"),
    (["export-ssp", "--stop-time", "0.01", "--out", "{out}.ssp"], "--stop-time 0.01: a finite time of at least"),
    (["export-ssp", "--set", "battery.q_rated_ah=abc", "--out", "{out}.ssp"], "q_rated_ah"),
    (["step-study", "--steps", "0.2", "0.3", "--out", "{out}"], "each step must be half the one before"),
    (["deviations", "--step", "0", "--out", "{out}"], "--step 0.0: the communication step must lie in (0, 1] s"),
    (["compare-topologies", "--converter-efficiency", "1.5", "--out", "{out}"], "an efficiency in [0.5, 1]"),
    (["run", "--step", "0.03", "--out", "{out}"], "not a whole number of 0.03 s steps"),
    # 3. one validated reader per input: cycles, SSP/SSD/SSV/SSM, rule and network files, checkpoints, FMU folders
    (["run", "--cycle", "bogus", "--out", "{out}"], "bogus"),
    (["run", "--cycle", "/nonexistent/cycle.csv", "--out", "{out}"], "cycle.csv"),
    (["run", "--cycle", "{late_start}", "--out", "{out}"], "starts at t = 10 s"),
    (["run", "--cycle", "{decreasing}", "--out", "{out}"], "time"),
    (["run", "--cycle", "{negative}", "--out", "{out}"], "negative"),
    (["run", "--cycle", "{bad_columns}", "--out", "{out}"], "time_s"),
    (
        ["run", "--cycle", "{too_fast}", "--out", "{out}"],
        "speed 100000 m/s (360000 km/h) at t = 20 s (sample 2) is beyond a plausible 70 m/s",
    ),
    (
        ["run", "--cycle", "{jump}", "--out", "{out}"],
        "acceleration 30 m/s² from t = 0 s to 1 s (samples 0-1) is beyond a plausible ±10 m/s²",
    ),
    (["run", "--cycle", "{empty_cycle}", "--out", "{out}"], "empty.csv"),
    (["run", "--set", "fuel_cell.n_cells=4294967361", "--out", "{out}"], "is a 32-bit integer"),
    (
        ["run", "--set", "battery.soc_init=2", "--out", "{out}"],
        "parameter 'battery.soc_init': must lie in [0.0, 1.0], got 2.0",
    ),
    (
        ["run", "--set", "ems.fuzzy_rules_file={rules_unordered}", "--out", "{out}"],
        "unordered.toml: trapezoid breakpoints must not decrease: (400.0, 1600.0, 500.0, 1700.0)",
    ),
    (
        ["run", "--set", "ems.fuzzy_rules_file={rules_empty}", "--out", "{out}"],
        "no_rules.toml: the rule table is empty",
    ),
    (
        ["run", "--set", "ems.fuzzy_rules_file={rules_gap}", "--out", "{out}"],
        "gap.toml: 'p_load_w': no set covers 600 to 800 of its range",
    ),
    (
        ["run", "--set", "ems.fuzzy_rules_file={rules_beyond}", "--out", "{out}"],
        "beyond.toml: 'soc': set H (0.85, 0.85, 1.5, 1.5) reaches beyond the range [0.0, 1.0]",
    ),
    (["run", "--set", "ems.fuzzy_rules_file=123", "--out", "{out}"], "cannot read the fuzzy system 123 (No such"),
    (["run", "--ssp", "{missing}", "--out", "{out}"], "missing.ssp"),
    (["run", "--ssp", "{not_zip}", "--out", "{out}"], "not.ssp"),
    (["run", "--ssp", "{zero_step}", "--out", "{out}"], "baseStepSize"),
    (["run", "--ssp", "{corrupt_fmu}", "--out", "{out}"], "Battery.fmu"),
    (["run", "--ssp", "{unknown_parameter}", "--out", "{out}"], "soc_initial"),
    (["run", "--ssp", "{unknown_connector}", "--out", "{out}"], "soc_start"),
    (["run", "--fmu-dir", "{a_file}", "--out", "{out}"], "a_file.txt"),
    (["batch", "--cycles", "bogus", "--out", "{out}"], "bogus"),
    (["tune", "--battery-control", "pi", "--cycle", "bogus", "--out", "{out}"], "bogus"),
    (["tune", "--battery-control", "pi", "--resume", "--out", "{out}"], "no checkpoint"),
    (["train-ann", "--initial", "{missing}", "--out", "{out}"], "no network weights"),
    (["train-ann", "--initial", "{a_file}", "--out", "{out}"], "not a network file"),
    (["train-ann", "--initial", "{thesis_network}", "--out", "{out}"], "hidden sizes [80, 60, 30], not"),
    (["export-ssp", "--cycle", "bogus", "--out", "{out}.ssp"], "bogus"),
    (
        ["run", "--fmu-dir", "{corrupt_fmu_dir}", "--out", "{out}"],
        "Battery.fmu is not an FMU (not a zip archive); remove it, and the FMUs are rebuilt",
    ),
    (["run", "--fmu-dir", "{folder_fmu_dir}", "--out", "{out}"], "EMS.fmu is not a file; remove it"),
    (["run", "--cycle", "{wide_field}", "--out", "{out}"], "wide.csv: line 3: field larger than field limit"),
    (
        ["run", "--cycle", "{complex_mat}", "--out", "{out}"],
        "complex.mat: 'cyc_mph' is complex; it must be a real numeric matrix",
    ),
    (["run", "--cycle", "{text_mat}", "--out", "{out}"], "text.mat: 'cyc_mph' is text"),
    (["run", "--cycle", "{transposed_mat}", "--out", "{out}"], "'cyc_mph' is 2 x 3: its rows look like time and speed"),
    (
        ["run", "--ems", "ann", "--set", "ems.ann_weights_file={ann_unknown_key}", "--out", "{out}"],
        "is not a network file (unknown key 'unexpected'",
    ),
    (
        ["run", "--ems", "ann", "--set", "ems.ann_weights_file={ann_other_scaling}", "--out", "{out}"],
        "is not this EMS's",
    ),
    (
        ["run", "--ssp", "{malformed_ssv}", "--out", "{out}"],
        "component 'ems': parameter file resources/bound.ssv is not well-formed XML (line 1, column",
    ),
    (["run", "--ssp", "{missing_ssv}", "--out", "{out}"], "parameter file resources/none.ssv not found in the SSP"),
    (["run", "--ssp", "{ssv_outside}", "--out", "{out}"], "parameter file '../../../etc/passwd' lies outside the SSP"),
    (["run", "--ssp", "{not_a_parameter_set}", "--out", "{out}"], "is not an SSP 1.0 parameter set"),
    (["run", "--ssp", "{entities}", "--out", "{out}"], "SystemStructure.ssd declares a document type or entities"),
    (["run", "--ssp", "{truncated_ssd}", "--out", "{out}"], "SystemStructure.ssd is not well-formed XML (line"),
    (["run", "--ssp", "{fmu_outside}", "--out", "{out}"], "FMU '../../EMS.fmu' lies outside the SSP"),
    (["run", "--ssp", "{no_model_description}", "--out", "{out}"], "FMU Battery.fmu holds no modelDescription.xml"),
    (
        ["run", "--ssp", "{no_binaries}", "--out", "{out}"],
        "FMU Battery.fmu has no binary for this platform (binaries/linux64/Battery.so)",
    ),
    (["run", "--ssp", "{late_start_ssp}", "--out", "{out}"], "startTime='5.0': this project's masters start at 0 s"),
    (["run", "--ssp", "{mapping}", "--out", "{out}"], "ParameterMapping (.ssm) is not supported"),
    (["libcosim", "--ssp", "{late_start_ssp}", "--out", "{out}"], "startTime='5.0'"),
    (["libcosim", "--ssp", "{missing}", "--out", "{out}"], "missing.ssp"),
    (["libcosim", "--ssp", "{no_stop}", "--out", "{out}"], "no stop time"),
    (["ecos", "--ssp", "{missing}", "--out", "{out}"], "missing.ssp"),
    (["ecos", "--ssp", "{not_zip}", "--out", "{out}"], "not.ssp"),
    (["compare-masters", "--ssp", "{good_ssp}", "--masters", "bogus", "--out", "{out}"], "unknown master 'bogus'"),
    (["compare-masters", "--ssp", "{missing}", "--out", "{out}"], "missing.ssp"),
    (["cycles", "bogus"], "bogus"),
    (["fmu-docs", "--fmu-dir", "{a_file}", "--out", "{out}"], "a_file.txt"),
    # 4. parameters by the FMUs' contract: names, types, ranges, refused values named instance.parameter
    (["run", "--set", "fuel_cell.n_cells=2.5", "--out", "{out}"], "needs a whole number"),
    (["run", "--set", "battery.capacity=3", "--out", "{out}"], "'battery.capacity' is not a parameter of Battery.fmu"),
    (["run", "--set", "battery.soc_intt=0.5", "--out", "{out}"], "did you mean soc_init"),
    (["run", "--set", "nosuch.x=1", "--out", "{out}"], "no instance 'nosuch'"),
    (["run", "--set", "battery.soc_init=abc", "--out", "{out}"], "a number is needed"),
    (["run", "--set", "battery.soc_init=inf", "--out", "{out}"], "must be finite"),
    (["run", "--set", "noequals", "--out", "{out}"], "expected instance.parameter=value"),
    (["run", "--set", "battery=3", "--out", "{out}"], "expected instance.parameter=value"),
    (["run", "--ems", "flc", "--set", "ems.strategy=rule", "--out", "{out}"], "contradict each other"),
    (["run", "--cycle", "udds", "--set", "drive_cycle.cycle=ftp", "--out", "{out}"], "contradict each other"),
    (["export-ssp", "--set", "battery.capacity=1", "--out", "{out}.ssp"], "'battery.capacity' is not a parameter"),
    # resources checked before any work
    (["batch", "--workers", "200", "--out", "{out}"], "a local cluster at most"),
    (["tune", "--battery-control", "pi", "--particles", "100000000", "--out", "{out}"], "1 to 10000"),
    (["run", "--algebraic-iterations", "1000000", "--out", "{out}"], "0 to 100 exchanges"),
    # a choice made twice, or not at all
    (["run", "--cycle", "", "--out", "{out}"], "no cycle named"),
    (["run", "--set", "battery.soc_init=0.7", "--set", "battery.soc_init=0.8", "--out", "{out}"], "given twice"),
    (
        ["batch", "--ems", "flc", "--cycles", "udds", "--set", "ems.strategy=rule", "--workers", "0", "--out", "{out}"],
        "contradicts the case's ems 'flc'",
    ),
    # the MPC's horizon and predictor
    (["run", "--ems", "mpc", "--set", "ems.mpc_horizon_s=0", "--out", "{out}"], "ems.mpc_horizon_s = 0.0"),
    (["run", "--ems", "mpc", "--set", "ems.mpc_horizon_s=2000", "--out", "{out}"], "at most the cycle's 1369 s"),
    (["run", "--ems", "mpc", "--set", "ems.mpc_predictor=oracle", "--out", "{out}"], "unknown predictor 'oracle'"),
    (["run", "--ems", "mpc", "--set", "ems.mpc_step_s=60", "--out", "{out}"], "mpc_step_s"),
    # 5. the command line's own choices
    (["run", "--ems", "bogus", "--out", "{out}"], "invalid choice: 'bogus'"),
    (["run", "--battery-control", "bogus", "--out", "{out}"], "invalid choice: 'bogus'"),
    (["run", "--algorithm", "bogus", "--out", "{out}"], "invalid choice: 'bogus'"),
    (["batch", "--ems", "bogus", "--out", "{out}"], "invalid choice: 'bogus'"),
    (["tune", "--battery-control", "bogus", "--out", "{out}"], "invalid choice: 'bogus'"),
    (["train-ann", "--held-out", "bogus", "--out", "{out}"], "invalid choice: 'bogus'"),
    (["controller-study", "--controllers", "fuzzy", "--out", "{out}"], "invalid choice: 'fuzzy'"),
]


@pytest.mark.parametrize("args, message", ROWS, ids=[" ".join(a) for a, _ in ROWS])
def test_bad_input_is_a_named_error_and_loses_nothing(files, tmp_path, args, message):
    out = tmp_path / "out"
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(fill(args, files, out))
        except SystemExit as exc:  # argparse and the --set parser leave this way
            code = exc.code if isinstance(exc.code, int) else (print(exc.code, file=stderr) or 1)
    text = stderr.getvalue()
    assert code in (1, 2), f"exit status {code}; stderr: {text}"
    assert "Traceback" not in text, text
    assert message in text, text
    assert not out.exists() or not any(out.iterdir()), f"{out} was written: {list(out.iterdir())}"
    assert (Path(files["existing"]) / "report.md").read_text() == OLD_REPORT
    assert not list(tmp_path.glob(".*partial*")), "a partial folder was left behind"


def test_a_second_run_into_the_same_folder_at_the_same_time_is_refused(tmp_path):
    from orchestrator.results.output_folder import OutputFolder, OutputFolderError

    with OutputFolder(tmp_path / "out") as first:
        (first.path / "steps.parquet").write_text("first run")
        with pytest.raises(OutputFolderError, match="being written by another command"):
            OutputFolder(tmp_path / "out")
    assert (tmp_path / "out" / "steps.parquet").read_text() == "first run"


def test_a_failed_run_replaces_an_old_folder_whole(tmp_path, fmu_dir):
    """The old report must not survive beside a new failed run's summary (a run that failed while
    stepping: its cycle ends at 10 s and after_end is 'error')."""
    from orchestrator.results.output_folder import write_marker

    cycle = tmp_path / "short.csv"
    cycle.write_text("time_s,speed_mps\n0,0\n5,3\n10,0\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text(OLD_REPORT)
    write_marker(out, "run", ["report.md"])  # an earlier run's folder, its manifest
    code = cli.main(
        [
            "run",
            "--cycle",
            str(cycle),
            "--set",
            "drive_cycle.after_end=error",
            "--stop-time",
            "20",
            "--fmu-dir",
            str(fmu_dir),
            "--out",
            str(out),
            "--replace",
        ]
    )
    assert code == 1
    report = (out / "report.md").read_text()  # the failed run's own, saying so
    assert report != OLD_REPORT and "**stopped**" in report
    assert "ended at 10 s" in (out / "summary.json").read_text()


def test_a_refused_parameter_leaves_an_old_folder_as_it_was(tmp_path, fmu_dir):
    """Refused before any step: nothing of the new run is written, the old one stays whole."""
    from orchestrator.results.output_folder import write_marker

    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text(OLD_REPORT)
    write_marker(out, "run", ["report.md"])
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        code = cli.main(
            ["run", "--set", "battery.soc_init=1.5", "--fmu-dir", str(fmu_dir), "--out", str(out), "--replace"]
        )
    assert code == 1
    assert stderr.getvalue().strip().splitlines()[-1] == (
        "error: parameter 'battery.soc_init': must lie in [0.0, 1.0], got 1.5"
    )
    assert (out / "report.md").read_text() == OLD_REPORT and not (out / "summary.json").exists()


@pytest.mark.parametrize("signal_name, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_an_interrupt_stops_the_run_and_keeps_what_was_done(tmp_path, fmu_dir, signal_name, code):
    """Ctrl-C or SIGTERM during the run: "interrupted at t = ...", the partial results written like a
    failed run's, exit 128 + the signal (no FMU is blamed)."""
    import json
    import os
    import re
    import signal
    import subprocess
    import sys
    import threading
    import time

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "run",
            "--cycle",
            "ftp",
            "--step",
            "0.05",
            "--fmu-dir",
            str(fmu_dir),
            "--out",
            str(out),
        ],
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONFAULTHANDLER": "1"},
    )
    seen = bytearray()
    reader = threading.Thread(
        target=lambda: [seen.extend(c) for c in iter(lambda: os.read(proc.stderr.fileno(), 4096), b"")], daemon=True
    )
    reader.start()
    deadline = time.monotonic() + 120
    # wait for the stepping to report progress (no fixed sleep): the progress bar past 5 %
    while (
        time.monotonic() < deadline
        and proc.poll() is None
        and not any(int(p) >= 5 for p in re.findall(rb"(\d+)%", bytes(seen)))
    ):
        time.sleep(0.02)
    proc.send_signal(getattr(signal, signal_name))
    proc.wait(timeout=120)
    reader.join(timeout=10)
    proc.stderr.close()
    err = bytes(seen).decode(errors="replace")
    assert proc.returncode == code, err
    assert f"stopped by {signal_name}: interrupted at t = " in err
    assert "FMU '" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and not summary["completed"]
    assert 0 < summary["simulated_time_s"] < 2477
    assert (out / "steps.parquet").is_file() and (out / "report.md").is_file()


def test_an_interrupted_batch_keeps_the_runs_done(tmp_path, fmu_dir):
    """SIGINT during a serial batch: the run under way ends as interrupted, no further run starts, the
    table holds the runs done, exit 130."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "batch"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "batch",
            "--cycles",
            "udds",
            "ftp",
            "--ems",
            "flc",
            "--battery-control",
            "pi",
            "wnn_pi",
            "--workers",
            "0",
            "--fmu-dir",
            str(fmu_dir),
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONFAULTHANDLER": "1"},
    )
    deadline = time.monotonic() + 120
    while not list(out.glob(".udds_flc_wnn_pi.partial-*")) and time.monotonic() < deadline:
        time.sleep(0.01)  # the second run is under way (the first is done: the runs are in order)
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "stopped by SIGINT after 1 complete runs of 4" in err
    table = pd.read_csv(out / "comparison.csv")
    assert list(table["battery_control"]) == ["pi", "wnn_pi"] and list(table["completed"]) == [True, False]
    assert not (out / "ftp_flc_pi").exists()  # no run started after the signal


def test_a_diverged_run_is_an_error_not_a_completed_run(tmp_path, fmu_dir):
    """A vehicle a hundred times too heavy drives the bus far out of its range: the master stops
    the run at the first step outside the system description's physical ranges, names the signal,
    and the run is reported as failed, with what was recorded until then."""
    import json

    out = tmp_path / "out"
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(
            [
                "run",
                "--set",
                "drive_cycle.mass_kg=1e5",
                "--stop-time",
                "60",
                "--fmu-dir",
                str(fmu_dir),
                "--out",
                str(out),
            ]
        )
    assert code == 1
    # the battery FMU refuses the current first (39 kA at 22.75 s), naming it
    assert "input 'i_bat_a' = 39403.6 at t = 22.75 s is beyond what the model can take" in stderr.getvalue()
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["completed"] and "diverged" in summary["error"]
    assert 0 < summary["simulated_time_s"] < 60


def test_the_master_stops_a_run_whose_signal_leaves_its_physical_range(fmu_dir):
    """The master's own check, behind the FMUs': a signal outside the system description's ranges
    (here a range drawn tight on purpose) stops the run at the first step outside, named."""
    from orchestrator.masters.master import MasterError, MasterOptions, run_system
    from orchestrator.system import vehicle_system

    system = vehicle_system("udds")
    system.ranges = {"ultracapacitor.v_bus_v": (295.0, 305.0)}
    with pytest.raises(
        MasterError,
        match=r"the run diverged at t = .* ultracapacitor.v_bus_v = .* is outside its "
        r"physical range \[295, 305\]",
    ) as err:
        run_system(system, fmu_dir, MasterOptions(stop_time_s=300.0))
    steps = err.value.result.steps
    assert 100 < steps["time"].iloc[-1] < 300


def test_replace_never_deletes_what_this_tool_did_not_write(tmp_path, monkeypatch):
    """--replace takes an empty folder or an earlier output (marked), never a user's folder, the
    current folder or one above it; a symbolic link is followed, not replaced."""
    from orchestrator.results.output_folder import OutputFolder, OutputFolderError

    users = tmp_path / "mine"
    users.mkdir()
    (users / "thesis.tex").write_text("mine")
    with pytest.raises(OutputFolderError, match="did not write"):
        OutputFolder(users, replace=True)
    monkeypatch.chdir(users)
    for folder in (users, tmp_path):
        with pytest.raises(OutputFolderError, match="current folder or one of its parents"):
            OutputFolder(folder, replace=True)
    assert (users / "thesis.tex").read_text() == "mine"
    target = tmp_path / "target"
    with OutputFolder(target) as first:
        (first.path / "report.md").write_text("first")
    link = tmp_path / "link"
    link.symlink_to(target)
    with OutputFolder(link, replace=True) as second:
        (second.path / "report.md").write_text("second")
    assert link.is_symlink() and (target / "report.md").read_text() == "second"


def test_a_killed_runs_partial_folder_is_cleaned_and_a_full_disk_moves_nothing(tmp_path):
    import errno

    from orchestrator.results.output_folder import MARKER, OutputFolder, OutputFolderError, write_marker

    out = tmp_path / "out"
    with OutputFolder(out) as run:
        (run.path / "report.md").write_text("kept")
    stale = tmp_path / ".out.partial-999999999"  # a process that no longer exists
    stale.mkdir()
    write_marker(stale, "run")
    foreign = tmp_path / ".out.partial-999999998"  # not marked: not this tool's
    foreign.mkdir()
    with pytest.raises(OutputFolderError, match="writing the outputs failed"), OutputFolder(out, replace=True) as f:
        (f.path / "report.md").write_text("trunc")
        raise OSError(errno.ENOSPC, "No space left on device")
    assert not stale.exists() and foreign.exists()
    assert (out / "report.md").read_text() == "kept" and (out / MARKER).is_file()
    assert not list(tmp_path.glob(".out.partial-[0-8]*"))


def test_a_second_tune_into_a_tunes_folder_is_refused(tmp_path):
    from orchestrator.results.output_folder import OutputFolderError, WorkFolder

    out = tmp_path / "tune"
    with WorkFolder(out, "tune") as folder:
        (folder.path / "checkpoint.json").write_text("{}")
        with pytest.raises(OutputFolderError, match="being written by another command"):
            WorkFolder(out, "tune", resume=True)
    with pytest.raises(OutputFolderError, match="give --resume"):
        WorkFolder(out, "tune")
    with pytest.raises(OutputFolderError, match="holds the output of 'tune'"):
        WorkFolder(out, "controller-study", resume=True)
    WorkFolder(out, "tune", resume=True).close()


def test_install_copies_into_the_folder_the_user_names_and_nowhere_else(tmp_path):
    source = tmp_path / "presets.toml"
    source.write_text("[parameters]\n")
    (tmp_path / "data").mkdir()
    target = options.install_file(source, tmp_path / "data", "battery_control_tuned.toml")
    assert target == tmp_path / "data" / "battery_control_tuned.toml" and target.read_text() == "[parameters]\n"
    with pytest.raises(ValueError, match="--install .*missing: not an existing folder"):
        options.install_file(source, tmp_path / "missing", "battery_control_tuned.toml")
    assert not (tmp_path / "missing").exists()


def test_replace_removes_only_what_the_earlier_run_wrote(tmp_path, fmu_dir):
    """The marker holds the manifest of what a run wrote: a note the user added to a run folder
    stops ``--replace`` (named), and so does a folder another command wrote."""
    from orchestrator.results.output_folder import MARKER, marker_of

    out = tmp_path / "out"
    args = ["run", "--stop-time", "2", "--fmu-dir", str(fmu_dir), "--out", str(out)]
    assert cli.main(args) == 0
    written = marker_of(out)["files"]
    assert "report.md" in written and "summary.json" in written and MARKER not in written
    (out / "my_notes.txt").write_text("mine")
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        assert cli.main([*args, "--replace"]) == 1
    assert "my_notes.txt, which this tool did not write" in stderr.getvalue()
    assert (out / "my_notes.txt").read_text() == "mine" and (out / "report.md").is_file()
    (out / "my_notes.txt").unlink()
    assert cli.main([*args, "--replace"]) == 0
    tuned = tmp_path / "tuned"
    tuned.mkdir()
    (tuned / "checkpoint.json").write_text("{}")
    (tuned / MARKER).write_text('{"tool": "fchev-cosim", "command": "tune", "files": ["checkpoint.json"]}')
    with contextlib.redirect_stderr(stderr):
        assert cli.main(["run", "--stop-time", "2", "--fmu-dir", str(fmu_dir), "--out", str(tuned), "--replace"]) == 1
    assert "holds the output of 'tune', not of 'run'" in stderr.getvalue()
    assert (tuned / "checkpoint.json").is_file()


@pytest.mark.slow
@pytest.mark.parametrize(
    "command, started",
    [
        (["step-study", "--cycles", "udds", "--workers", "2"], "udds pi"),  # Dask workers under way
        (["train-ann"], "samples"),  # a co-simulation in this process, Ctrl-C inside an FMU's step
    ],
)
def test_a_study_stopped_by_ctrl_c_ends_in_one_line_and_leaves_no_process(tmp_path, fmu_dir, command, started):
    """SIGINT while a study runs: exit 130 with one line naming the command and where its outputs
    are, no traceback, and no worker process of it left running."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "study"
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", *command, "--fmu-dir", str(fmu_dir), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines, deadline = [], time.monotonic() + 300
    while time.monotonic() < deadline:  # until the study says its work is under way
        line = proc.stdout.readline()
        lines.append(line)
        if started in line or not line:
            break
    children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
    assert children or command[0] != "step-study", "the study's workers were not found"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, "".join(lines) + err
    assert "Traceback" not in err and f"interrupted: {command[0]} stopped; what it wrote is in {out}" in err, err
    deadline = time.monotonic() + 15  # the resource tracker ends a moment after its parent
    while (left := [pid for pid in children if Path(f"/proc/{pid}").exists()]) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert left == [], f"{command[0]} left its processes {left} running"


def test_a_build_that_runs_out_of_room_leaves_the_earlier_fmus_whole(tmp_path, fmu_dir):
    """A file-size limit (as a full disk) stops the build: one line naming the folder, the FMU that
    was there unchanged and no partial file beside it."""
    import resource
    import subprocess
    import sys

    out = tmp_path / "fmus"
    out.mkdir()
    earlier = (fmu_dir / "Battery.fmu").read_bytes()
    (out / "Battery.fmu").write_bytes(earlier)
    limit = 3 * 1024 * 1024  # below one FMU's size

    def limited():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator", "build-fmus", "--out", str(out), "--fmi-version", "2", "Battery"],
        capture_output=True,
        text=True,
        timeout=600,
        preexec_fn=limited,
    )
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines() == [
        f"error: building the FMUs into {out} failed: File too large; the FMUs there are left as they were"
    ]
    assert (out / "Battery.fmu").read_bytes() == earlier
    assert sorted(p.name for p in out.iterdir()) == ["Battery.fmu"]
    # a file of the user's named as a partial FMU would be is neither written nor removed
    (out / ".Battery.fmu.partial").write_text("mine")
    command = [sys.executable, "-m", "orchestrator", "build-fmus", "--out", str(out), "--fmi-version", "2", "Battery"]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (out / ".Battery.fmu.partial").read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == [".Battery.fmu.partial", "Battery.fmu"]
