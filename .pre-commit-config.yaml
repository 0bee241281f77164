# pre-commit hooks: `pip install pre-commit && pre-commit install` (once per clone), then every
# `git commit` runs them on the staged files; `pre-commit run --all-files` runs them on the tree.
# Local hooks on purpose: the tools come from PyPI at the versions pinned in pyproject.toml's
# `lint` extra (keep both in step), and their settings from pyproject.toml ([tool.ruff], [tool.mypy]).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy (public API, files from pyproject.toml)
        entry: mypy
        language: python
        additional_dependencies: ["mypy==2.4.1", "numpy>=2.1"]
        types_or: [python, pyi]
        pass_filenames: false
        require_serial: true
