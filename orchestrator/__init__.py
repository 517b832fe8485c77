"""The co-simulation side of the project: building the FMUs, running them, and reporting.

It knows FMUs and their wiring; the physics lives in :mod:`components`.
"""
