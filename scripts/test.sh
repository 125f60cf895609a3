#!/usr/bin/env bash
# Lint, type-check and run the whole test suite (2 xdist workers), setting up .venv if needed.
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
ruff check .
ruff format --check .
mypy
pytest -n 2 "$@"
