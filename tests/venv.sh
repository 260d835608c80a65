#!/usr/bin/env bash
# Source me: makes .venv (Python 3.11 + FMPy + pytest + what tests/requirements.txt lists)
# and reinstalls when the requirements change. Needs only python3 and a package index.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$(command -v python3.11 || command -v python3)"
venv="$root/.venv"
stamp="$venv/.requirements.sha256"
want="$(sha256sum "$root/tests/requirements.txt" | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "==> preparing $venv (FMPy, pytest) with $("$py" --version)"
  "$py" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$root/tests/requirements.txt"
  echo "$want" > "$stamp"
fi
export PYTHON="$venv/bin/python"
