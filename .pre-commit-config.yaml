# The checks of `make lint` before each commit (`pip install -e '.[dev]'`, `pre-commit install`).
# Local hooks run the tools installed in the project's .venv (the versions pyproject.toml pins),
# so a hook needs no download of its own and gives the same findings as `make lint`.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy src
        # the whole of src/ at once, as configured in pyproject.toml: a partial run misses
        # errors that a change causes in the files that import it
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        files: ^(src/|pyproject\.toml$)
