"""Build every FMU of the project: ``python build_fmus.py [--out DIR] [NAME ...]``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from orchestrator.exchange.build import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
