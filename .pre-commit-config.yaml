# The checks of `make lint`, as local hooks calling the tools of the project's .venv (pinned
# in pyproject's lint extra), so a commit needs no network. Set up once:
#   make lint                     # creates .venv with the lint tools
#   .venv/bin/pre-commit install  # then every `git commit` runs these hooks
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        files: ^(backend|tests|bench|migrations)/
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
        files: ^(backend|tests|bench|migrations)/
      - id: mypy
        name: mypy (whole backend, config in pyproject.toml)
        entry: .venv/bin/mypy
        language: system
        types_or: [python, pyi]
        files: ^backend/
        pass_filenames: false
