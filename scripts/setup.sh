#!/usr/bin/env bash
# Idempotent set-up: Debian packages (DESIGN §6), a virtual environment at .venv with the
# Python packages, and the C++ core built and installed into it. A rerun on a set-up machine
# only checks and rebuilds incrementally.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

debs=(build-essential pkg-config libeigen3-dev coinor-libipopt-dev liboctomap-dev
      libdynamicedt3d-dev libompl-dev libgtest-dev libgmock-dev libbenchmark-dev liblbfgspp-dev
      libnlopt-cxx-dev pybind11-dev libopenblas-dev libboost-serialization-dev
      libboost-filesystem-dev libboost-system-dev libssl-dev lua5.4 chromium chromium-driver)
missing=()
for p in "${debs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  sudo_cmd=""; [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  # apt-get update only when the package lists are missing or a package cannot be found.
  if ! $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" >/tmp/dapcf-apt.log 2>&1; then
    $sudo_cmd apt-get update -qq
    $sudo_cmd env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
fi

py="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$py" -m venv .venv
fi
stamp=.venv/.requirements-stamp
if [ ! -f "$stamp" ] || ! cmp -s requirements.txt "$stamp"; then
  echo "setup: installing Python packages"
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -r requirements.txt
  cp requirements.txt "$stamp"
fi

# Build the C++ core and the bindings with scikit-build-core into a persistent build
# directory (incremental), installing dapcf into .venv. Skip when nothing changed.
src_hash=$(find CMakeLists.txt pyproject.toml cmake cpp bindings python bench tests/cpp configs firmware -type f \
             -not -path '*/__pycache__/*' -print0 2>/dev/null | sort -z | xargs -0 sha1sum | sha1sum | cut -d' ' -f1)
if [ ! -f .venv/.build-stamp ] || [ "$(cat .venv/.build-stamp)" != "$src_hash" ]; then
  echo "setup: building the C++ core (incremental)"
  export CMAKE_BUILD_PARALLEL_LEVEL="${CMAKE_BUILD_PARALLEL_LEVEL:-2}"
  .venv/bin/python -m pip install -q --no-build-isolation --no-deps . \
      -Cbuild-dir=build/py -Ccmake.define.DAPCF_BUILD_TESTS=ON -Ccmake.define.DAPCF_BUILD_BENCH=ON
  echo "$src_hash" > .venv/.build-stamp
fi
bash scripts/build-lua32.sh   # Lua 5.3 as ArduPilot builds it (32-bit), for tests/python/test_lua_script.py
