"""The modelDescription.xml of a built FMU, completed to what FMI 2.0 asks and pythonfmu omits.

- **Units** on every Real (:mod:`orchestrator.exchange.units`), a ``UnitDefinitions`` table.
- **Outputs are ``initial="calculated"``**: each is computed by the model when initialisation ends,
  from the parameters and inputs (the stack voltage from the datasheet, the SOC from ``soc_init``,
  the bus voltage from ``v_init_v``, the cycle's length from ``cycle``), so a start value would not
  be what the output is. They are listed in ``ModelStructure/InitialUnknowns`` (depending on all
  knowns: the attribute ``dependencies`` left out).
- **Direct feedthrough** in ``ModelStructure/Outputs``: an output that follows an input within a
  step (without ``fmi2DoStep``) lists it; every other output has ``dependencies=""``. Each wrapper
  declares its own (``DIRECT_FEEDTHROUGH`` in ``fmus/<Name>.py``), e.g. the load current on the
  bus voltage, and the bus voltage on the three currents.
- **What the FMU needs of its host**, in ``VendorAnnotations``: Python version and packages.
- **The GUID is a hash of the FMU's contents** (every file but this one, and this one without its
  GUID and date), so the same sources give the same GUID and any change gives another.
"""

from __future__ import annotations

import hashlib
import uuid
import xml.etree.ElementTree as ET

from orchestrator.exchange.units import add_units

VENDOR = "fchev-cosim"


def _index_of(root: ET.Element) -> dict[str, int]:
    """Variable name -> its 1-based index in ModelVariables."""
    variables = root.find("ModelVariables")
    return {v.get("name"): k for k, v in enumerate(variables.findall("ScalarVariable"), start=1)}


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("fchev-cosim")
    except PackageNotFoundError:
        return "unknown"


def complete(
    xml_text: bytes, direct_feedthrough: dict[str, tuple[str, ...]], requires_python: str, packages: list[str]
) -> bytes:
    """The completed modelDescription (its GUID still pythonfmu's: see :func:`with_content_guid`)."""
    root = ET.fromstring(add_units(xml_text))
    index = _index_of(root)
    variables = root.find("ModelVariables").findall("ScalarVariable")
    outputs = [v for v in variables if v.get("causality") == "output"]
    for name, inputs in direct_feedthrough.items():
        known = {v.get("name") for v in outputs}
        if name not in known:
            raise ValueError(f"DIRECT_FEEDTHROUGH names '{name}', which is not an output")
        for i in inputs:
            if i not in index or variables[index[i] - 1].get("causality") != "input":
                raise ValueError(f"DIRECT_FEEDTHROUGH: '{name}' depends on '{i}', which is not an input")
    for v in outputs:
        v.set("initial", "calculated")
        for typed in v:
            typed.attrib.pop("start", None)
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    out_el = ET.SubElement(structure, "Outputs")
    for v in outputs:
        deps = " ".join(str(index[i]) for i in sorted(direct_feedthrough.get(v.get("name"), ()), key=index.get))
        ET.SubElement(out_el, "Unknown", index=str(index[v.get("name")]), dependencies=deps)
    initial = ET.SubElement(structure, "InitialUnknowns")
    for v in outputs:
        ET.SubElement(initial, "Unknown", index=str(index[v.get("name")]))
    _vendor_annotation(root, requires_python, packages)
    root.attrib.pop("generationDateAndTime", None)  # the GUID says which build this is
    # what is true of these FMUs: the binary is this project's runtime, which loads a Python as a
    # library in the host's process (no execution tool is started)
    root.set("generationTool", f"fchev-cosim {_version()} (pythonfmu slave API, the project's FMI runtime)")
    root.find("CoSimulation").set("needsExecutionTool", "false")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _vendor_annotation(root: ET.Element, requires_python: str, packages: list[str]) -> None:
    annotations = root.find("VendorAnnotations")
    if annotations is None:
        annotations = ET.Element("VendorAnnotations")
        children = list(root)
        after = (
            "CoSimulation",
            "ModelExchange",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
        )
        position = max((k + 1 for k, c in enumerate(children) if c.tag in after), default=0)
        root.insert(position, annotations)
    tool = ET.SubElement(annotations, "Tool", name=VENDOR)
    ET.SubElement(
        tool,
        "Python",
        requires=requires_python,
        packages=" ".join(packages),
        runtime="binaries/linux64: fmi2_runtime (binds to a Python at instantiation; see resources/fmu_runtime.txt)",
    )


def content_guid(files: dict[str, bytes]) -> str:
    """A GUID from the FMU's files (name -> bytes), the modelDescription's own GUID (2.0) or
    instantiation token (3.0) left out."""
    digest = hashlib.sha256()
    for name in sorted(files):
        data = files[name]
        if name == "modelDescription.xml":
            root = ET.fromstring(data)
            root.attrib.pop("guid", None)
            root.attrib.pop("instantiationToken", None)
            data = ET.tostring(root, encoding="UTF-8")
        digest.update(name.encode("utf-8") + b"\0" + hashlib.sha256(data).digest())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def with_guid(xml_text: bytes, guid: str) -> bytes:
    root = ET.fromstring(xml_text)
    root.set("guid", guid)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
