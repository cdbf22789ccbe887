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
# A mesh wall (DIR/meshes.xdmf): a cube of 12 triangles, 8 grains resting on its bottom; at the
# last time step ParaView's pressure x triangle area, summed, is the load on the mesh, the
# frame's wall_force in granula.h5 (its y component, negated: the bottom faces carry it all).
cat > "$tmp/mesh.toml" <<CASE
[simulation]
dimension = 3
dt = 1e-5
duration = 0.02

[[material]]
density = 1000.0
stiffness = 1e4
damping_ratio = 0.3

[[wall]]
type = "mesh"
name = "bin"
file = "$src/cases/meshes/unit_cube.stl"
scale = 0.1

[[particles]]
generator = "lattice"
count = 8
radius = 0.01
region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.04, 0.1] }

[output]
every = 0.01
progress = false
CASE
"$exe" run "$tmp/mesh.toml" --out "$tmp/mesh" --quiet || { echo "FAILED: granula run (mesh)"; exit 1; }
cat > "$tmp/mesh_load.py" <<'PY'
import sys
import paraview.simple as simple
from paraview import servermanager as sm
from vtk.numpy_interface import dataset_adapter as dsa
r = simple.Xdmf3ReaderS(FileName=[sys.argv[1]])
times = list(r.TimestepValues)
m = simple.MergeBlocks(Input=simple.CellSize(Input=r))
m.UpdatePipeline(times[-1])
d = dsa.WrapDataObject(sm.Fetch(m))
load = float((d.CellData["pressure"] * d.CellData["Area"]).sum())
print("frames=%d triangles=%d load=%.9g" % (len(times), d.GetNumberOfCells(), load))
PY
out=$("$pv" "$tmp/mesh_load.py" "$tmp/mesh/meshes.xdmf" 2>&1) || { echo "$out"; echo "FAILED: meshes.xdmf"; exit 1; }
echo "$out" | grep "frames=" || { echo "$out"; echo "FAILED: meshes.xdmf"; exit 1; }
want=$(/usr/bin/python3 -c "import h5py,sys; f=h5py.File(sys.argv[1],'r')['frames']; print('%.9g' % -f[sorted(f)[-1]]['wall_force'][1])" "$tmp/mesh/granula.h5") || { echo "FAILED: h5py"; exit 1; }
echo "$out" | grep -q "frames=3 triangles=12 load=" || { echo "FAILED: expected 3 frames of 12 triangles"; exit 1; }
got=$(echo "$out" | sed -n 's/.*load=//p')
/usr/bin/python3 -c "import sys; g, w = float(sys.argv[1]), float(sys.argv[2]); sys.exit(0 if w > 0 and abs(g - w) <= 1e-6 * w else 1)" "$got" "$want" ||
  { echo "FAILED: the pressure map's load $got, the mesh's wall_force $want"; exit 1; }
echo "mesh load: pressure map $got N, wall_force $want N"
echo "OK"
