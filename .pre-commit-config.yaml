# pre-commit hooks: the same checks as .ci/run, with the tools of the environment
# (pip install -e ".[dev]" && pre-commit install). Local hooks: nothing is fetched.
repos:
  - repo: local
    hooks:
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
      - id: ruff
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: mypy
        name: mypy (the package)
        entry: mypy
        language: system
        pass_filenames: false
        files: ^taichi_slider/
