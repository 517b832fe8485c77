import sys

try:
    from orchestrator.cli import main
except ModuleNotFoundError as exc:  # run from a checkout before the package and its dependencies are installed
    sys.exit(
        f"error: the Python package '{exc.name}' is missing: install the project first "
        "(python3 -m pip install -e . in the repository)"
    )

sys.exit(main())
