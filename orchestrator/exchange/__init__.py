"""How the FMUs meet other tools: the build (with the FMUs' native runtime), the completed
modelDescription (units, structure, GUID), SSP in and out, the FMU pages and the cross-check
artefacts."""
