#!/usr/bin/env bash
# Create .venv (Python 3.11) and install lcn-lab into it, with the extras named as arguments.
# Re-running is cheap: the install is skipped while pyproject.toml and the extras are unchanged.
set -euo pipefail
cd "$(dirname "$0")/.."

python=${PYTHON:-python3.11}
command -v "$python" >/dev/null 2>&1 || python=python3
if ! "$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
  echo "lcn-lab needs Python 3.11 (found: $("$python" --version 2>&1)); set PYTHON=/path/to/python3.11" >&2
  exit 2
fi
[[ -x .venv/bin/python ]] || "$python" -m venv .venv

extras=$(IFS=,; echo "$*")
spec="."
[[ -n $extras ]] && spec=".[${extras}]"
stamp=".venv/.lcn-installed"
want="$(sha256sum pyproject.toml | cut -d' ' -f1) ${extras}"
if [[ ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
  echo "Installing lcn-lab ${spec} into .venv (first time: a few minutes) ..."
  .venv/bin/python -m pip install --quiet --disable-pip-version-check --upgrade pip
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -e "$spec"
  echo "$want" > "$stamp"
fi
