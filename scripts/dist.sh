#!/usr/bin/env bash
# Release artefacts, built and checked the same way by scripts/check.sh (CI)
# and by the release workflow (.github/workflows/release.yml):
#
#   bash scripts/dist.sh tools        install the build tools (maturin, zig, auditwheel)
#   bash scripts/dist.sh wheel DIR    the release wheel into DIR; on Linux built for
#                                     manylinux2014 through zig and audited
#   bash scripts/dist.sh sdist DIR    the sdist into DIR, its file list checked
#   bash scripts/dist.sh smoke FILE   install a wheel or an sdist into a fresh venv
#                                     and run scripts/smoke.py there
#
# An sdist is built from scratch by pip in its own build environment, in the
# unoptimised `smoke` cargo profile (SDIST_BUILD_ARGS): the same sources and
# features as the release profile, without LLVM's optimisation, so CI proves
# the sdist is complete and compiles without paying a second optimised build.
set -euo pipefail
cd "$(dirname "$0")/.."

SDIST_BUILD_ARGS=${SDIST_BUILD_ARGS:---profile smoke --locked}

usage() {
  sed -n '2,15p' "$0" >&2
  exit 2
}

case "${1:-}" in
tools)
  python -m pip install -q "maturin>=1.9.4,<2" "ziglang==0.17.*" "auditwheel>=6.1"
  ;;
wheel)
  out=${2:?usage: dist.sh wheel DIR}
  if [ "$(uname -s)" = Linux ]; then
    maturin build --release --locked --zig --compatibility manylinux2014 -o "$out"
    for w in "$out"/pidsmc-*.whl; do python scripts/audit_wheel.py "$w"; done
  else
    maturin build --release --locked -o "$out"
  fi
  ;;
sdist)
  out=${2:?usage: dist.sh sdist DIR}
  maturin sdist -o "$out"
  python - "$out"/pidsmc-*.tar.gz <<'PY'
import sys, tarfile
name = sys.argv[1]
with tarfile.open(name) as tar:
    files = {m.name.split("/", 1)[1] for m in tar.getmembers() if "/" in m.name}
need = {"LICENSE", "README.md", "pyproject.toml", "Cargo.toml", "Cargo.lock",
        "crates/dynamics/Cargo.toml", "crates/pidsmc-py/Cargo.toml",
        "python/pidsmc/__init__.py", "python/pidsmc/_core.pyi", "python/pidsmc/py.typed"}
missing = sorted(need - files)
junk = sorted(f for f in files if f.split("/")[0] in {"target", ".venv", "dist", ".git"})
if missing or junk:
    sys.exit(f"sdist {name}: missing {missing}, should not contain {junk[:5]}")
print(f"sdist {name}: {len(files)} files, LICENSE, Cargo.lock and both crates included")
PY
  ;;
smoke)
  file=${2:?usage: dist.sh smoke FILE}
  file=$(cd "$(dirname "$file")" && pwd)/$(basename "$file")
  fresh=$(mktemp -d)
  trap 'rm -rf "$fresh"' EXIT
  python -m venv "$fresh/venv"
  py="$fresh/venv/bin/python"
  [ -x "$py" ] || py="$fresh/venv/Scripts/python.exe"
  "$py" -m pip install -q -U pip
  case "$file" in
  *.whl) "$py" -m pip install -q "$file" ;;
  *.tar.gz)
    # from scratch: pip's own build environment, a fresh cargo target dir
    env -u CARGO_TARGET_DIR "$py" -m pip install -q \
      --config-settings=build-args="$SDIST_BUILD_ARGS" "$file"
    ;;
  *) usage ;;
  esac
  smoke=$(pwd)/scripts/smoke.py
  cd "$fresh"
  if [ "$(uname -s)" = Linux ]; then
    # no Rust toolchain in sight: only the venv and the system's binaries
    env -i HOME="$fresh" PATH="$(dirname "$py"):/usr/bin:/bin" "$py" "$smoke"
  else
    "$py" "$smoke" --toolchain-ok
  fi
  ;;
*) usage ;;
esac
