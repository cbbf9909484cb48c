#!/usr/bin/env bash
# Every check of the project, from a fresh clone: installs what it needs
# (into ./.venv unless a virtual environment is active), then runs
# rustfmt, clippy, cargo test, ruff, mypy, stubtest, pytest (on the release
# wheel: manylinux2014 through zig, audited), the benchmarks' short profiles,
# the docs (sphinx -W, examples run), the release workflow's checks, the
# wheel in a fresh venv with no Rust toolchain on PATH, and the sdist built
# from scratch in another.
set -euo pipefail
cd "$(dirname "$0")/.."

# Each step prints the wall time and the CPU time (user + sys, of the
# processes it ran) of the one before it.
times_file=$(mktemp)
cpu_now() { # sets $cpu: `times` in this shell, not in $(...) (a subshell has no children)
  times >"$times_file"
  cpu=$(awk 'NR == 2 { split($1, u, "m"); split($2, s, "m"); printf "%d", u[1] * 60 + u[2] + s[1] * 60 + s[2] }' "$times_file")
}
step_name=""
step_start=$SECONDS
step_cpu=0
step() {
  cpu_now
  [ -z "$step_name" ] || printf '    (%s: %d s, cpu %d s)\n' "$step_name" $((SECONDS - step_start)) $((cpu - step_cpu))
  step_name=$*
  step_start=$SECONDS
  step_cpu=$cpu
  printf '\n==> %s\n' "$*"
}

if [ -z "${VIRTUAL_ENV:-}" ]; then
  step "virtual environment ./.venv"
  "${PYTHON:-python3}" -m venv .venv
  # shellcheck disable=SC1091
  . .venv/bin/activate
fi
python -m pip install -q -U pip
bash scripts/dist.sh tools # maturin, zig, auditwheel

step "cargo fmt --check"
cargo fmt --all -- --check
step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets -- -D warnings
step "cargo test"
cargo test --workspace --profile ci

step "the release wheel (abi3, manylinux2014 through zig, fat LTO), audited: auditwheel show"
rm -rf dist
bash scripts/dist.sh wheel dist
wheel=$(ls dist/pidsmc-*.whl)
step "install the release wheel with the test and docs tools (the tests run on what ships)"
python -m pip install -q --force-reinstall --no-deps "$wheel"
python -m pip install -q "${wheel}[dev,bench,docs]"

step "ruff"
ruff format --check python tests scripts docs
ruff check python tests scripts docs
step "mypy"
mypy
step "stubtest"
python -m mypy.stubtest pidsmc._core
step "pytest"
# -n auto: one worker per core (pytest-xdist); every test is independent
pytest -q -n auto

step "benchmarks, short profiles (smoke: they build and run; compare.py fails if a baseline disagrees with pidsmc)"
bench_out=$(mktemp -d)
# --workspace: the features of `cargo test --workspace`, so the library built
# there is reused (`-p pidsmc-dynamics` alone unifies fewer features and
# rebuilds it)
PIDSMC_BENCH_QUICK=1 cargo bench --profile ci --workspace --bench core -- --noplot \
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

step "docs: API reference and guide, warnings as errors; every example run (doctest)"
rm -rf docs/_build
sphinx-build -W --keep-going -q -b html docs docs/_build/html
sphinx-build -W --keep-going -q -b doctest docs docs/_build/doctest || {
  cat docs/_build/doctest/output.txt
  exit 1
}
sed -n '/^Doctest summary/,$p' docs/_build/doctest/output.txt

step "release workflow (GitHub Actions schema) and the release gate (version, changelog)"
check-jsonschema --builtin-schema vendor.github-workflows .github/workflows/release.yml
python scripts/release_check.py

step "the release wheel in a fresh venv, no Rust toolchain on PATH"
bash scripts/dist.sh smoke "$wheel"

step "the sdist, built from scratch in a fresh venv (unoptimised smoke cargo profile), smoke test"
bash scripts/dist.sh sdist dist
bash scripts/dist.sh smoke dist/pidsmc-*.tar.gz

step "all checks passed"
cpu_now
printf '    (total: %d s, cpu %d s)\n' "$SECONDS" "$cpu"
rm -f "$times_file"
