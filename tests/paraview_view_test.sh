#!/bin/sh
# CTest: a short real run, loaded headless with scripts/paraview_view.py --count (the grain
# count must match) and scripts/paraview_contacts.py --count (the contact lines must be the
# last frame's contacts). Exit 77 (SKIP_RETURN_CODE) when pvpython is absent.
# Usage: paraview_view_test.sh GRANULA_EXE SOURCE_DIR
exe=$1
src=$2
pv=${PVPYTHON:-$(command -v pvpython)}
if [ -z "$pv" ] || [ ! -x "$pv" ]; then
  echo "SKIPPED: pvpython not found (Debian: apt-get install paraview python3-paraview)"
  exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cat > "$tmp/case.toml" <<'CASE'
[simulation]
dimension = 3
dt = 1e-5
duration = 0.002

[[material]]
density = 1000.0
stiffness = 1e4
damping_ratio = 0.3

[[wall]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.1, 0.1, 0.1]
open = ["+y"]

[[particles]]
generator = "lattice"
count = 8
radius = 0.01
region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.1, 0.1] }

[output]
every = 0.001
progress = false
contacts = true
CASE
"$exe" run "$tmp/case.toml" --out "$tmp/out" --quiet || { echo "FAILED: granula run"; exit 1; }
out=$("$pv" "$src/scripts/paraview_view.py" "$tmp/out" --count 2>&1) || { echo "$out"; echo "FAILED: paraview_view.py"; exit 1; }
echo "$out"
echo "$out" | grep -qx "grains=8" || { echo "FAILED: expected grains=8"; exit 1; }
# The force chains (DIR/contacts.xdmf): the lines at the last frame are its contact table's
# rows, the contacts column of series.csv's last row.
col=$(head -n 1 "$tmp/out/series.csv" | tr ',' '\n' | grep -nx contacts | cut -d: -f1)
want=$(tail -n 1 "$tmp/out/series.csv" | cut -d, -f"$col")
out=$("$pv" "$src/scripts/paraview_contacts.py" "$tmp/out" --count 2>&1) || { echo "$out"; echo "FAILED: paraview_contacts.py"; exit 1; }
echo "$out" | grep -x "contacts=.*"
[ "$want" -gt 0 ] || { echo "FAILED: no contacts in the last frame"; exit 1; }
echo "$out" | grep -qx "contacts=$want" || { echo "FAILED: expected contacts=$want"; exit 1; }
echo "OK"
