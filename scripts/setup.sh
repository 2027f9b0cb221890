#!/usr/bin/env bash
# Idempotent set-up: the Debian package libllvm19 (Dr.Jit's CPU back end, docs/rendering.md),
# a virtual environment in .venv and boresim installed into it with all its extras.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}

if ! ls /usr/lib/*/libLLVM-19.so* /usr/lib/*/libLLVM.so.19* >/dev/null 2>&1; then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""
    [ "$(id -u)" = 0 ] || SUDO="sudo"
    echo "setup: installing libllvm19 (Mitsuba's LLVM back end)" >&2
    $SUDO apt-get update -qq || true
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libllvm19 \
      || echo "setup: libllvm19 not installed; rendering falls back to scalar (slower)" >&2
  else
    echo "setup: no apt-get; without libLLVM >= 19 rendering falls back to scalar" >&2
  fi
fi

# mrcal, the optional calibration peer (Debian's python3-mrcal, for the system Python): the
# tests load boresim's .cameramodel exports with it; without it they say so and skip that check
if ! /usr/bin/python3 -c "import mrcal" >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  SUDO=""
  [ "$(id -u)" = 0 ] || SUDO="sudo"
  echo "setup: installing python3-mrcal (the mrcal peer)" >&2
  $SUDO apt-get update -qq >/dev/null 2>&1 || true
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq python3-mrcal >/dev/null \
    || echo "setup: python3-mrcal not installed; the mrcal check is skipped" >&2
fi

stamp="$VENV/.boresim-installed"
want=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -c1-16)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$VENV/bin/boresim" ]; then
  exit 0
fi
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e ".[geometry,render,bench,dev]"
echo "$want" > "$stamp"
