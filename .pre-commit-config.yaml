# pre-commit install: ruff's lint and format on every commit, as .ci/run checks them
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: python3 -m ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: python3 -m ruff format
        language: system
        types: [python]
