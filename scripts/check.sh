#!/usr/bin/env bash
# Every check of the project, from a fresh clone: installs what it needs
# (into ./.venv unless a virtual environment is active), then runs
# rustfmt, clippy, cargo test, ruff, mypy, stubtest, pytest, the benchmarks'
# short profiles, and installs
# the built wheel into a fresh venv with no Rust toolchain on PATH.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

if [ -z "${VIRTUAL_ENV:-}" ]; then
  step "virtual environment ./.venv"
  "${PYTHON:-python3}" -m venv .venv
  # shellcheck disable=SC1091
  . .venv/bin/activate
fi
python -m pip install -q -U pip
python -m pip install -q "maturin>=1.9.4,<2"

step "cargo fmt --check"
cargo fmt --all -- --check
step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets -- -D warnings
step "cargo test"
cargo test --workspace --profile ci

step "build the abi3 wheel (quick-to-build ci profile) and install it with the test tools"
rm -rf dist
maturin build --profile ci -q -o dist
wheel=$(ls dist/pidsmc-*.whl)
python -m pip install -q --force-reinstall --no-deps "$wheel"
python -m pip install -q "${wheel}[dev,bench]"

step "ruff"
ruff format --check python tests
ruff check python tests
step "mypy"
mypy
step "stubtest"
python -m mypy.stubtest pidsmc._core
step "pytest"
pytest -q

step "benchmarks, short profiles (smoke: they build and run; compare.py fails if a baseline disagrees with pidsmc)"
bench_out=$(mktemp -d)
PIDSMC_BENCH_QUICK=1 cargo bench --profile ci -p pidsmc-dynamics --bench core -- --noplot \
  > "$bench_out/criterion.txt" 2>&1 || {
  cat "$bench_out/criterion.txt"
  exit 1
}
grep -c 'time:' "$bench_out/criterion.txt" | sed 's/^/criterion benches run: /'
python benches/compare.py --quick --out "$bench_out/results.json" > "$bench_out/compare.txt" || {
  cat "$bench_out/compare.txt"
  exit 1
}
tail -n 12 "$bench_out/compare.txt"
rm -rf "$bench_out"

step "the wheel in a fresh venv, no Rust toolchain on PATH"
fresh=$(mktemp -d)
python -m venv "$fresh/venv"
"$fresh/venv/bin/python" -m pip install -q "$wheel"
(
  cd "$fresh"
  env -i HOME="$fresh" PATH="$fresh/venv/bin:/usr/bin:/bin" python - <<'PY'
import shutil
import pidsmc
assert shutil.which("cargo") is None and shutil.which("rustc") is None, "toolchain visible"
r = pidsmc.simulate(pidsmc.paper_scenario().with_params({"t_final": 0.5}), "pid_smc", dt=1e-4)
assert r.status == "ok", r
print("fresh venv:", pidsmc.__version__, r)
PY
)
rm -rf "$fresh"
step "all checks passed"
