#!/bin/sh
# CTest: the run loop's reductions a step at 2 ranks, from the summary's `comm per step` line
# (parallel::comm_counts), as the difference of a 400- and a 200-step run (the loop's start
# cancels): a settling bed without holes makes one a step (the blow-up guard's, which carries
# the next step's list test), the seed tray two (and the exits' agreement). Two before
# 2026-12-25's Simulation::reduce_flags, three on the tray.
# Usage: comm_counts_test.sh GRANULA_EXE SOURCE_DIR MPIEXEC
exe=$1
src=$2
mpiexec=${3:-mpirun}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cat > "$tmp/bed.toml" <<'CASE'
[simulation]
dimension = 3
dt = 2e-6
duration = 1.0
integrator = "verlet"

[[material]]
density = 2500.0
stiffness = 1e4
damping_ratio = 0.3
friction = 0.5

[[wall]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.03, 0.05, 0.03]
open = ["+y"]

[[particles]]
generator = "lattice"
count = 2000
radius = 0.001
region = { min = [0.0, 0.0, 0.0], max = [0.03, 0.05, 0.03] }

[output]
every = 0.0
progress = false
CASE
per_step() {  # CASE STEPS: the printed reductions a step
  "$mpiexec" --oversubscribe --allow-run-as-root -np 2 "$exe" run "$1" --steps "$2" --out "$tmp/out" --overwrite \
    --no-progress > "$tmp/log" 2>&1 || { cat "$tmp/log"; echo "FAILED: granula run $1 --steps $2"; exit 1; }
  sed -n 's/^comm per step (max over ranks): \([0-9.e+-]*\) reductions.*/\1/p' "$tmp/log"
}
check() {  # NAME CASE EXPECTED
  a=$(per_step "$2" 200)
  b=$(per_step "$2" 400)
  [ -n "$a" ] && [ -n "$b" ] || { echo "FAILED: no 'comm per step' line for $1"; cat "$tmp/log"; exit 1; }
  awk -v a="$a" -v b="$b" -v want="$3" -v name="$1" 'BEGIN {
    r = (b * 400 - a * 200) / 200
    printf "%s: %.4f reductions a step (200 steps: %s, 400: %s; expected %d)\n", name, r, a, b, want
    exit (r > want - 0.01 && r < want + 0.01) ? 0 : 1 }' || { echo "FAILED: $1"; exit 1; }
}
check "settling bed, no holes" "$tmp/bed.toml" 1
check "seed tray (holes)" "$src/cases/seed_tray.toml" 2
echo "passed"
