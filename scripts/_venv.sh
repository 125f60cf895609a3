# Sourced by the entry scripts: create .venv and install the project when missing or stale.
# The stamp is the hash of pyproject.toml, so a dependency change re-installs on the next call.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
stamp="$venv/.swarmnet-installed"
want="$(sha256sum "$root/pyproject.toml" | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ]; then
  echo "swarmnet: creating $venv" >&2
  python3 -m venv "$venv"
fi
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  echo "swarmnet: installing dependencies into $venv (first run only; log: $venv/install.log)" >&2
  if ! { "$venv/bin/python" -m pip install --quiet --upgrade pip &&
         "$venv/bin/python" -m pip install --quiet -e "$root[dev,plot]"; } >"$venv/install.log" 2>&1; then
    tail -n 30 "$venv/install.log" >&2
    echo "swarmnet: installation failed; the full log is $venv/install.log" >&2
    exit 1
  fi
  echo "$want" > "$stamp"
fi
# The project's bytecode, written now if missing or stale (~0.1 s when up to date): with
# PYTHONDONTWRITEBYTECODE=1 (set on some machines and in python images) an editable install
# would otherwise compile its ~100 modules from source at every start, 0.15-0.2 s of each
# `swarm sim` (docs/benchmarks.md, "swarm sim's start-up").
"$venv/bin/python" -m compileall -q "$root/swarmnet" "$root/cli" >/dev/null || true
# swarm sim's kernels compiled ahead of time, once per source (~1 min; ~0.2 s when up to
# date): a run then loads them without numba's ~0.3 s. Without a C compiler, or on a failure,
# it says so in one line and swarm sim uses numba's JIT as before (docs/design.md).
"$venv/bin/python" -m swarmnet.sim.aot_build || true
export PATH="$venv/bin:$PATH"
cd "$root"
