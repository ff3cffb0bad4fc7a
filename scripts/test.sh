#!/usr/bin/env bash
# Set up .venv with the test tools and run the whole suite: lint, format check, tests.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh test
.venv/bin/ruff check .
.venv/bin/ruff format --check .
exec .venv/bin/python -m pytest "$@"
