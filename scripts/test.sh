#!/usr/bin/env bash
# Lint, type-check and run the whole test suite (2 xdist workers), setting up .venv if needed.
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
ruff check .
ruff format --check .
mypy
# Exit code 5 is "no test selected" (a path or -k given that matches only one of the parts).
pytest -n 2 -m "not timing" "$@" || [ $? -eq 5 ]
# Latency measurements run alone: a second test worker on the 2 cores would be measured too.
pytest -m timing "$@" || [ $? -eq 5 ]
