#!/usr/bin/env bash
# Set up .venv and start the dashboard on its embedded defaults (http://127.0.0.1:8000).
# With LCN_EXECUTOR=ray the ray extra is installed too.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ ${LCN_EXECUTOR:-local} == ray ]]; then bash scripts/setup.sh ray; else bash scripts/setup.sh; fi
exec .venv/bin/lcn serve "$@"
