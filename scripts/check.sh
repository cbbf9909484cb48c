#!/usr/bin/env bash
# Every check of the project, from a fresh clone: installs what it needs
# (into ./.venv unless a virtual environment is active), then runs
# rustfmt, clippy, cargo test, ruff, mypy, stubtest, pytest (on the release
# wheel: manylinux2014 through zig, audited), the benchmarks' short profiles,
# the docs (sphinx -W, examples run), the release workflow's checks, the
# wheel in a fresh venv with no Rust toolchain on PATH, and the sdist built
# from scratch in another. The release wheel and the Python requirements
# are built and installed beside clippy and cargo test, and the two fresh
# venvs beside the steps after pytest (see "Background jobs").
set -euo pipefail
cd "$(dirname "$0")/.."

# Each step prints the wall time and the CPU time (user + sys, of the
# processes it ran) of the one before it.
times_file=$(mktemp)
cpu_now() { # sets $cpu: `times` in this shell, not in $(...) (a subshell has no children)
  times >"${1:-$times_file}"
  cpu=$(awk 'NR == 2 { split($1, u, "m"); split($2, s, "m"); printf "%d", u[1] * 60 + u[2] + s[1] * 60 + s[2] }' "${1:-$times_file}")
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

# Background jobs: a step that leaves a core idle (the release wheel's fat
# LTO is one thread; pip mostly waits on the network; a fresh venv's smoke
# test is one process) runs beside the others instead of after them.
# `bg NAME TITLE CMD...` starts CMD in its own process group, its output to
# a log; `await NAME` waits for it, prints the log with its wall and CPU
# times, and stops the run if it failed. Nothing that measures time runs
# beside a job: pytest (its Ctrl-C latency tests) runs between the two
# groups of jobs. CMD is a program, not a shell function (set -e does not
# hold inside the `if` that collects its status).
bg_dir=$(mktemp -d)
# shellcheck disable=SC2317 # called by the trap
stop_jobs() {
  local f
  for f in "$bg_dir"/*.pid; do
    [ -e "$f" ] && kill -- "-$(cat "$f")" 2>/dev/null
  done
  rm -rf "$bg_dir" "$times_file"
}
trap stop_jobs EXIT
bg() {
  local name=$1 title=$2
  shift 2
  printf '    (started in the background: %s)\n' "$title"
  set -m # the job's own process group, so stop_jobs stops its children too
  (
    set +m
    start=$SECONDS
    if "$@"; then rc=0; else rc=$?; fi
    cpu_now "$bg_dir/$name.times"
    printf '    (%s: %d s in the background, cpu %d s)\n' "$title" $((SECONDS - start)) "$cpu"
    exit "$rc"
  ) >"$bg_dir/$name.log" 2>&1 &
  echo $! >"$bg_dir/$name.pid"
  set +m
}
await() {
  local name=$1 rc=0
  wait "$(cat "$bg_dir/$name.pid")" || rc=$?
  rm -f "$bg_dir/$name.pid"
  cat "$bg_dir/$name.log"
  [ "$rc" -eq 0 ] || {
    echo "check.sh: the background job '$name' failed (exit $rc)"
    exit "$rc"
  }
}

if [ -z "${VIRTUAL_ENV:-}" ]; then
  step "virtual environment ./.venv"
  "${PYTHON:-python3}" -m venv .venv
  # shellcheck disable=SC1091
  . .venv/bin/activate
fi
python -m pip install -q -U pip
bash scripts/dist.sh tools # maturin, zig, auditwheel

rm -rf dist
bg wheel "the release wheel (abi3, manylinux2014 through zig, thin LTO), audited: auditwheel show" \
  bash scripts/dist.sh wheel dist
python scripts/requirements.py dev bench docs >"$bg_dir/requirements.txt"
bg requirements "the wheel's requirements and the test, bench and docs tools" \
  python -m pip install -q -r "$bg_dir/requirements.txt"

step "cargo fmt --check"
cargo fmt --all -- --check
step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets -- -D warnings
step "cargo test"
cargo test --workspace --profile ci

step "install the release wheel (the tests run on what ships)"
await wheel
await requirements
wheel=$(ls dist/pidsmc-*.whl)
python -m pip install -q --force-reinstall --no-deps "$wheel"
python -m pip check

step "pytest"
# -n auto: one worker per core (pytest-xdist); every test is independent
pytest -q -n auto

bg smoke_wheel "the release wheel in a fresh venv, no Rust toolchain on PATH" \
  bash scripts/dist.sh smoke "$wheel"
bg sdist "the sdist, built from scratch in a fresh venv (unoptimised smoke cargo profile), smoke test" \
  bash -c 'bash scripts/dist.sh sdist dist && bash scripts/dist.sh smoke dist/pidsmc-*.tar.gz'

step "ruff"
ruff format --check python tests scripts docs
ruff check python tests scripts docs
step "mypy"
mypy
step "stubtest"
python -m mypy.stubtest pidsmc._core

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
# (its timings are a smoke run's: the sdist job builds beside it)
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

step "the background jobs: the release wheel and the sdist in fresh venvs"
await smoke_wheel
await sdist

step "all checks passed"
cpu_now
printf '    (total: %d s, cpu %d s)\n' "$SECONDS" "$cpu"
