#!/usr/bin/env bash
# Set up .venv with the test tools and run the whole suite: lint, format check, tests.
# --quick: the same lint, format check and layer contracts, then only the tests not marked slow
# (a couple of minutes, for working; CI runs the whole suite). Other arguments go to pytest.
# The tests run in parallel (pytest-xdist), one worker more than the machine has cores: most of
# them wait on a server, a worker process or a browser as often as they compute. A module's
# costly fixtures (a dashboard, Chromium, Ray) are set up once on each worker that runs one of its
# tests. Keeping the browser tests on one worker (an xdist_group) with the slow tests handed out
# first was tried: the suite took 996 s against 886 s (the heaviest tests all ran at once, and
# the browser tests in a row). LCN_TEST_WORKERS=0 runs them in this process, one after another.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=()
if [[ ${1:-} == --quick ]]; then
  shift
  quick=(-m "not slow")
fi
bash scripts/setup.sh test
# The browser tests drive Debian's Chromium through Playwright (never a browser Playwright downloads).
if [[ ! -x /usr/bin/chromium ]]; then
  echo "Installing Debian's chromium for the browser tests (once) ..."
  as_root=(); [[ $(id -u) -eq 0 ]] || as_root=(sudo -n)
  export DEBIAN_FRONTEND=noninteractive
  "${as_root[@]}" apt-get install -y -q chromium >/dev/null 2>&1 \
    || { "${as_root[@]}" apt-get update -q >/dev/null && "${as_root[@]}" apt-get install -y -q chromium >/dev/null; } \
    || echo "Could not install chromium: the browser tests will be skipped (CI fails them instead)." >&2
fi
.venv/bin/ruff check .
.venv/bin/ruff format --check .
# the import-layer contracts in pyproject.toml (docs/architecture.md): its report only on a break
layers=$(.venv/bin/lint-imports 2>&1) || { echo "$layers"; exit 1; }
echo "import layers: $(grep -o 'Contracts: .*' <<<"$layers")"
workers=${LCN_TEST_WORKERS:-$(( $(nproc) + 1 ))}
parallel=(-n "$workers" --dist loadgroup)
[[ $workers == 0 ]] && parallel=()
exec .venv/bin/python -m pytest "${parallel[@]}" "${quick[@]}" "$@"
