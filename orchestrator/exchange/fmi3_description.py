"""The FMI 3.0 modelDescription.xml of an FMU, written from its completed FMI 2.0 one.

The FMI 3.0 build of each FMU has the same variables as the 2.0 build: the same names, value
references, causalities, variabilities, start values, units and descriptions (the contract in
SYSTEM.md), in 3.0's form:

- ``Real`` → ``Float64``, ``Integer`` → ``Int32``, ``Boolean``, ``String`` (its start value as a
  ``<Start value=…>`` element); attributes on the variable element itself.
- One independent variable ``time`` [s] (value reference :data:`TIME_VALUE_REFERENCE`, answered by
  the runtime from the instance's time), as FMI 3.0 expects every model to declare it.
- ``ModelStructure``: every output as ``<Output>`` with the same direct feedthrough as 2.0, but as
  value references (2.0 lists indices); every calculated output as ``<InitialUnknown>`` (depending
  on all knowns: no ``dependencies`` attribute).
- ``CoSimulation``: the capabilities the runtime has (FMU state get/set and serialisation, variable
  step size) and the ones it has not, said outright: no event mode, no intermediate update, no
  early return.
- The host requirements in an ``Annotations/Annotation`` of type ``fchev-cosim``.

The ``instantiationToken`` is set afterwards from the FMU's contents, as the 2.0 GUID is.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from orchestrator.exchange.fmi_types import FMI3_TYPE
from orchestrator.exchange.model_description import VENDOR

TIME_VALUE_REFERENCE = 1_000_000
"""Value reference of the independent variable ``time`` in every FMI 3.0 FMU (above the model's
own, which pythonfmu numbers from 0); the runtime is compiled with it (``FCHEV_TIME_VR``)."""
PLATFORM = "x86_64-linux"
"""FMI 3.0's platform tuple of the one binary the 3.0 FMUs carry (pythonfmu's Windows library is an
FMI 2.0 runtime and has no 3.0 counterpart)."""

_ROOT_ATTRIBUTES = (
    "modelName",
    "description",
    "author",
    "version",
    "copyright",
    "license",
    "generationTool",
    "variableNamingConvention",
)
_VARIABLE_ATTRIBUTES = ("name", "valueReference", "description", "causality", "variability", "initial")
_TYPED_ATTRIBUTES = ("declaredType", "quantity", "unit", "displayUnit", "relativeQuantity", "min", "max", "nominal")


class Fmi3DescriptionError(ValueError):
    """The FMI 2.0 model description has something FMI 3.0 cannot say the same way."""


def _co_simulation(cs2: ET.Element) -> ET.Element:
    cs = ET.Element("CoSimulation")
    cs.set("modelIdentifier", cs2.get("modelIdentifier"))
    cs.set("needsExecutionTool", cs2.get("needsExecutionTool", "false"))
    cs.set("canBeInstantiatedOnlyOncePerProcess", cs2.get("canBeInstantiatedOnlyOncePerProcess", "false"))
    cs.set("canGetAndSetFMUState", cs2.get("canGetAndSetFMUstate", "false"))
    cs.set("canSerializeFMUState", cs2.get("canSerializeFMUstate", "false"))
    cs.set("canHandleVariableCommunicationStepSize", cs2.get("canHandleVariableCommunicationStepSize", "false"))
    for name in ("providesIntermediateUpdate", "mightReturnEarlyFromDoStep", "hasEventMode"):
        cs.set(name, "false")
    return cs


def _variable(sv: ET.Element) -> ET.Element:
    typed = next(iter(sv), None)
    if typed is None or typed.tag not in FMI3_TYPE:
        raise Fmi3DescriptionError(
            f"variable '{sv.get('name')}': type {getattr(typed, 'tag', None)} has no FMI 3.0 form here"
        )
    var = ET.Element(FMI3_TYPE[typed.tag])
    for name in _VARIABLE_ATTRIBUTES:
        if sv.get(name) is not None:
            var.set(name, sv.get(name))
    for name in _TYPED_ATTRIBUTES:
        if typed.get(name) is not None:
            var.set(name, typed.get(name))
    start = typed.get("start")
    if start is not None:
        if typed.tag == "String":
            ET.SubElement(var, "Start", value=start)
        else:
            var.set("start", start)
    return var


def fmi3_description(xml_2_0: bytes) -> bytes:
    """The FMI 3.0 model description (its ``instantiationToken`` still to be set)."""
    src = ET.fromstring(xml_2_0)
    if src.get("fmiVersion") != "2.0":
        raise Fmi3DescriptionError(f"expected an FMI 2.0 model description, got fmiVersion={src.get('fmiVersion')}")
    root = ET.Element("fmiModelDescription", fmiVersion="3.0")
    for name in _ROOT_ATTRIBUTES:
        if src.get(name) is not None:
            root.set(name, src.get(name))
    root.set("instantiationToken", "")
    root.append(_co_simulation(src.find("CoSimulation")))
    units = src.find("UnitDefinitions")
    if units is not None:
        root.append(units)
    categories = src.find("LogCategories")
    if categories is not None:
        for category in categories:
            text = category.get("description", "")
            category.set("description", text.replace("fmi2", "fmi3"))
        root.append(categories)
    experiment = src.find("DefaultExperiment")
    if experiment is not None:
        root.append(experiment)
    tool = src.find(f"VendorAnnotations/Tool[@name='{VENDOR}']")
    annotations = None
    if tool is not None:
        annotations = ET.Element("Annotations")  # the last element in FMI 3.0
        annotation = ET.SubElement(annotations, "Annotation", type=VENDOR)
        for child in tool:
            if child.get("runtime"):
                where = "binds to a Python at instantiation; see resources/fmu_runtime.txt"
                child.set("runtime", f"binaries/{PLATFORM}: fmi3_runtime ({where})")
            annotation.append(child)

    scalars = src.find("ModelVariables").findall("ScalarVariable")
    references = [int(sv.get("valueReference")) for sv in scalars]
    if TIME_VALUE_REFERENCE in references or any(sv.get("name") == "time" for sv in scalars):
        raise Fmi3DescriptionError("a model variable already has the name or value reference of 'time'")
    variables = ET.SubElement(root, "ModelVariables")
    time = ET.SubElement(
        variables,
        "Float64",
        name="time",
        valueReference=str(TIME_VALUE_REFERENCE),
        description="Simulation time",
        causality="independent",
        variability="continuous",
    )
    if units is not None and units.find("Unit[@name='s']") is not None:
        time.set("unit", "s")
    for sv in scalars:
        variables.append(_variable(sv))

    structure = ET.SubElement(root, "ModelStructure")
    by_index = dict(enumerate(references, start=1))
    outputs2 = src.findall("ModelStructure/Outputs/Unknown")
    for unknown in outputs2:
        output = ET.SubElement(structure, "Output", valueReference=str(by_index[int(unknown.get("index"))]))
        listed = unknown.get("dependencies")
        if listed is not None:
            output.set("dependencies", " ".join(str(by_index[int(k)]) for k in listed.split()))
    for unknown in src.findall("ModelStructure/InitialUnknowns/Unknown"):
        initial = ET.SubElement(structure, "InitialUnknown", valueReference=str(by_index[int(unknown.get("index"))]))
        listed = unknown.get("dependencies")
        if listed is not None:
            initial.set("dependencies", " ".join(str(by_index[int(k)]) for k in listed.split()))
    if annotations is not None:
        root.append(annotations)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def with_token(xml_text: bytes, token: str) -> bytes:
    root = ET.fromstring(xml_text)
    root.set("instantiationToken", token)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
