#!/usr/bin/env bash
# Create .venv (Python 3.11) and install lcn-lab into it, with the extras named as arguments.
# Re-running is cheap: the install is skipped while pyproject.toml is unchanged and the extras
# asked for are installed already.
set -euo pipefail
cd "$(dirname "$0")/.."

python=${PYTHON:-python3.11}
command -v "$python" >/dev/null 2>&1 || python=python3
if ! "$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
  echo "lcn-lab needs Python 3.11 (found: $("$python" --version 2>&1)); set PYTHON=/path/to/python3.11" >&2
  exit 2
fi
[[ -x .venv/bin/python ]] || "$python" -m venv .venv

# The stamp holds pyproject.toml's hash and every extra installed so far: asking for extras
# already there (the dashboard's none after the tests' "test") installs nothing, and a new extra
# installs the union, so the README's two commands never reinstall each other's.
stamp=".venv/.lcn-installed"
hash=$(sha256sum pyproject.toml | cut -d' ' -f1)
have_hash="" have_extras=""
[[ -f $stamp ]] && read -r have_hash have_extras < "$stamp" || true
union=$(printf '%s\n' ${have_extras//,/ } "$@" | sed '/^$/d' | sort -u | paste -sd, -)
if [[ $have_hash != "$hash" || $union != "$have_extras" ]]; then
  spec="."
  [[ -n $union ]] && spec=".[${union}]"
  echo "Installing lcn-lab ${spec} into .venv (first time: a few minutes) ..."
  .venv/bin/python -m pip install --quiet --disable-pip-version-check --upgrade pip
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -e "$spec"
  echo "$hash $union" > "$stamp"
fi
