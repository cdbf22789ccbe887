#!/bin/bash
# Soak test of checkpoints and restarts (not in CI): the 3D seed tray with its hopper, three
# holes and two feeders runs at 2 ranks, is killed with SIGKILL at random moments and is
# restarted from DIR/checkpoint.h5 on 1, 2, 3, 1, 2, 3, ... ranks, for a wall-clock budget;
# at the end its state must equal, bit for bit, that of a run never killed.
#
# The design:
# * The case is cases/seed_tray_3d.toml (6 150 balls, RK2, dt = 1.5e-5 s) with two feeders
#   (300 balls/s each, above the second and third holes, so the tray keeps grains while the
#   holes drain it and the feeders' state crosses every restart), duration 1 000 s (never
#   reached), a frame every 0.1 s and [checkpoint] wall_every = CKPT s, so that a kill loses
#   at most CKPT s of work plus the restart's start-up. It is written to WORK/case.toml.
# * The kill schedule: intervals drawn uniformly from [KILL_MIN, KILL_MAX] s of wall time by
#   Python's random.Random(SEED), printed at the start; each interval is counted from the
#   launch of the run it kills. A kill is SIGKILL to the run's process group (mpirun and the
#   ranks) and to every process below it: nothing gets to write or flush.
# * Each restart is `granula run --restart WORK/soak/checkpoint.h5 --until 1000` on the next
#   rank count of 1, 2, 3 (a kill before the first checkpoint starts the run again from the
#   case). A run that exits by itself before its kill is a failure.
# * When the budget (WALL s from the start of the first run) is over, the running restart is
#   killed like the others (that kill counts) and the last restart, on the next rank count,
#   runs to T, the first multiple of 0.1 s at least 0.1 s past the killed state's time, so
#   that it redoes the lost work and ends at a frame. The reference runs the case from the
#   start to the same --until T at 2 ranks, never killed, into WORK/ref.
# * Compared bit for bit (Debian's python3 with h5py and numpy): the last frame of granula.h5
#   (time, step, and id, position, velocity, angular_velocity sorted by id), /counters and
#   counters.csv; also every frame of granula.h5 and the final checkpoint.h5 (/state but the
#   skin, every /grains field sorted by id), which must agree as well.
# * Lost work per kill: the wall time of the killed run that no checkpoint keeps (from its
#   last checkpoint's mtime, or from its launch if it wrote none, to the kill), and the
#   simulated time between the checkpoint restarted from (/state/time) and the killed state,
#   extrapolated from the killed run's last progress line (one every 10 s, time-stamped by
#   this script) at that line's steps/s (a run killed before its first line: from its launch
#   at the last steps/s seen, an upper bound; before any progress line at all: unknown, left
#   out of the simulated time lost).
# * The summary: kills survived, restarts by rank count, lost work per kill (mean, max), the
#   durations, PASS or FAIL; exit 1 on a mismatch (or a run that fails), 0 on PASS.
#
# Usage: bench/soak.sh [--wall SECONDS] [--kill-min S] [--kill-max S] [--ckpt S]
#                      [--seed N] [--work DIR]
#   defaults: --wall 1800 --kill-min 60 --kill-max 180 --ckpt 20 --seed 31
#   --work defaults to /tmp/granula-soak (emptied first). granula is $GRANULA, else
#   build/granula; mpirun from PATH.
set -u
root=$(cd "$(dirname "$0")/.." && pwd)
exe=${GRANULA:-build/granula}
[[ $exe = /* ]] || exe=$root/$exe
wall=1800 kmin=60 kmax=180 ckpt=20 seed=31 work=/tmp/granula-soak
while [ $# -gt 0 ]; do
  case $1 in
    --wall) wall=$2; shift 2 ;;
    --kill-min) kmin=$2; shift 2 ;;
    --kill-max) kmax=$2; shift 2 ;;
    --ckpt) ckpt=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -u/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "soak.sh: unknown argument '$1' (--help)" >&2; exit 2 ;;
  esac
done
[ -x "$exe" ] || { echo "soak.sh: no executable $exe (set GRANULA)" >&2; exit 2; }
py=/usr/bin/python3
if [ "$(id -u)" = 0 ]; then export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1; fi
frame=0.1
rm -rf "$work" && mkdir -p "$work" || exit 2
case=$work/case.toml run=$work/soak ref=$work/ref events=$work/events.txt
# The case: the 3D tray, longer, fewer frames, two feeders, wall-clock checkpoints.
sed -e 's/^duration = .*/duration = 1000.0/' -e "s/^every = 0.02$/every = $frame/" \
  "$root/cases/seed_tray_3d.toml" > "$case"
cat >> "$case" <<EOF

[[feeder]]
radius = 0.004
rate = 300.0
velocity = [0.0, -0.3, 0.0]
region = { min = [0.22, 0.34, 0.005], max = [0.30, 0.40, 0.045] }

[[feeder]]
radius = 0.004
rate = 300.0
velocity = [0.0, -0.3, 0.0]
region = { min = [0.34, 0.34, 0.005], max = [0.44, 0.40, 0.045] }

[checkpoint]
wall_every = $ckpt
EOF
grep -q "^every = $frame$" "$case" || { echo "soak.sh: no [output] every" >&2; exit 2; }
if ! "$exe" check "$case" > "$work/check.log" 2>&1; then
  echo "soak.sh: the case fails check:" >&2
  cat "$work/check.log" >&2
  exit 2
fi

# The kill schedule (enough intervals for the budget at the shortest interval).
n_sched=$(awk -v w="$wall" -v k="$kmin" 'BEGIN { print int(w / k) + 2 }')
sched=$($py -c "import random,sys; r = random.Random($seed)
print(' '.join('%.1f' % r.uniform($kmin, $kmax) for _ in range($n_sched)))")
echo "soak: $exe, case $case"
echo "soak: wall budget $wall s, kills every $kmin-$kmax s (seed $seed)," \
  "checkpoints every $ckpt s wall"
echo "soak: schedule (s): $sched"

stamp='import sys, time
for line in sys.stdin:
    sys.stdout.write("%.3f %s" % (time.time(), line))
    sys.stdout.flush()'
pid=""
launch() {  # launch RANKS LOG ARGS...: the run in a process group of its own (setsid), its output time-stamped
  local n=$1 log=$2
  shift 2
  setsid bash -c 'n=$1 exe=$2 st=$3; shift 3
    mpirun -np "$n" --oversubscribe --allow-run-as-root "$exe" "$@" 2>&1 |
      /usr/bin/python3 -u -c "$st"' \
    soak-run "$n" "$exe" "$stamp" "$@" > "$log" 2>&1 < /dev/null &
  pid=$!
}
descendants() {  # every process below $1
  local c
  for c in $(ps -o pid= --ppid "$1"); do echo "$c"; descendants "$c"; done
}
hardkill() {  # SIGKILL to the run's group and every process below it, at once
  local all
  all="$1 $(descendants "$1")"
  kill -KILL -- "-$1" $all 2> /dev/null
  wait "$1" 2> /dev/null
  for p in $all; do while kill -0 "$p" 2> /dev/null; do sleep 0.05; done; done
}
ck_attr() { $py -c "import h5py; print(repr(float(h5py.File('$1', 'r')['state'].attrs['$2'])))"; }
now() { date +%s.%N; }

t_start=$(now)
ranks=2 k=0 i=0 sps_seen=0
declare -A by_ranks=([1]=0 [2]=0 [3]=0)
cycle=(1 2 3)
log=$run.0.log
launch 2 "$log" run "$case" --out "$run" --overwrite
t_launch=$(now)
echo "soak: run 0 at 2 ranks (pid $pid)"
: > "$events"
while :; do
  interval=$(echo "$sched" | awk -v i=$((k + 1)) '{ print $i }')
  t_kill=$(awk -v a="$t_launch" -v b="$interval" 'BEGIN { printf "%.3f", a + b }')
  t_end=$(awk -v a="$t_start" -v b="$wall" 'BEGIN { printf "%.3f", a + b }')
  final=0
  if awk -v a="$t_kill" -v b="$t_end" 'BEGIN { exit !(a >= b) }'; then t_kill=$t_end final=1; fi
  while awk -v a="$(now)" -v b="$t_kill" 'BEGIN { exit !(a < b) }'; do
    if ! kill -0 "$pid" 2> /dev/null; then
      wait "$pid"
      echo "soak: FAIL: the run ended by itself before its kill (exit $?); its log:"
      tail -20 "$log"
      exit 1
    fi
    sleep 0.2
  done
  hardkill "$pid"
  tk=$(now)
  k=$((k + 1))
  # The state killed: the last progress line, extrapolated to the kill at its steps/s.
  read -r w_p t_p sps < <(awk '$2 == "t" && $3 == "=" { w = $1; t = $4; s = $8 }
    END { print w, t, s }' "$log")
  dt=$(sed -n 's/^dt = //p' "$case")
  if [ -f "$run/checkpoint.h5" ]; then
    t_ck=$(ck_attr "$run/checkpoint.h5" time)
    w_ck=$(stat -c %.3Y "$run/checkpoint.h5")
  else
    t_ck=0 w_ck=$t_launch
  fi
  # No progress line yet (a run killed in its first 10 s): from the launch at the last
  # steps/s seen, an upper bound (the start-up counts as computing).
  [ -n "$sps" ] && sps_seen=$sps
  t_state=$(awk -v w="$w_p" -v t="$t_p" -v s="$sps_seen" -v d="$dt" -v tk="$tk" -v c="$t_ck" \
    -v l="$t_launch" 'BEGIN { print w == "" ? c + (tk - l) * s * d : t + (tk - w) * s * d }')
  lost_s=$(awk -v a="$t_state" -v b="$t_ck" 'BEGIN { x = a - b; printf "%.4f", x < 0 ? 0 : x }')
  # (no progress line in any run yet: no steps/s to extrapolate from)
  [ -z "$w_p" ] && [ "$sps_seen" = 0 ] && lost_s=-
  # The wall time lost: this run's time since its last checkpoint, or since its launch.
  lost_w=$(awk -v a="$tk" -v b="$w_ck" -v l="$t_launch" \
    'BEGIN { printf "%.1f", a - (b > l ? b : l) }')
  ranks=${cycle[$(((k - 1) % 3))]}
  by_ranks[$ranks]=$((by_ranks[$ranks] + 1))
  echo "$k $lost_w $lost_s $t_ck $t_state $ranks" >> "$events"
  printf 'soak: kill %d at %.0f s (run %d, +%s s): checkpoint t = %.4f s, ' \
    "$k" "$(awk -v a="$tk" -v b="$t_start" 'BEGIN { print a - b }')" "$i" "$interval" "$t_ck"
  if [ "$lost_s" = - ]; then
    printf 'killed at t unknown; lost %s s wall, simulated: unknown (no progress line yet)' "$lost_w"
  else
    printf 'killed at t ~ %.4f s; lost %s s wall, %s s simulated' "$t_state" "$lost_w" "$lost_s"
  fi
  printf '; restart on %d rank(s)\n' "$ranks"
  i=$((i + 1))
  log=$run.$i.log
  if [ $final = 1 ]; then
    until_t=$(awk -v t="$t_state" -v f="$frame" 'BEGIN { printf "%.1f", (int(t / f) + 2) * f }')
    echo "soak: wall budget over; the last restart (run $i, $ranks rank(s)) runs to t = $until_t s"
    t_f0=$(now)
    mpirun -np "$ranks" --oversubscribe --allow-run-as-root "$exe" \
      run --restart "$run/checkpoint.h5" --until "$until_t" > "$log" 2>&1
    rc=$?
    t_f1=$(now)
    [ $rc = 0 ] || { echo "soak: FAIL: the last restart exited $rc:"; tail -20 "$log"; exit 1; }
    break
  fi
  if [ -f "$run/checkpoint.h5" ]; then
    launch "$ranks" "$log" run --restart "$run/checkpoint.h5" --until 1000
  else
    launch "$ranks" "$log" run "$case" --out "$run" --overwrite
  fi
  t_launch=$(now)
done
t_soak=$(awk -v a="$(now)" -v b="$t_start" 'BEGIN { printf "%.0f", a - b }')

echo "soak: the reference: 2 ranks, never killed, to t = $until_t s"
t_r0=$(now)
if ! mpirun -np 2 --oversubscribe --allow-run-as-root "$exe" run "$case" --out "$ref" \
  --until "$until_t" > "$ref.log" 2>&1; then
  echo "soak: FAIL: the reference run failed:"
  tail -20 "$ref.log"
  exit 1
fi
t_ref=$(awk -v a="$(now)" -v b="$t_r0" 'BEGIN { printf "%.0f", a - b }')

$py - "$run" "$ref" > "$work/compare.txt" <<'EOF'
import sys
import h5py
import numpy as np

a_dir, b_dir = sys.argv[1], sys.argv[2]
bad = []


def frame(g):
    o = np.argsort(g["id"][...], kind="stable")
    out = {"time": g.attrs["time"].tobytes(), "step": g.attrs["step"].tobytes()}
    for k in ("id", "position", "velocity", "angular_velocity"):
        out[k] = np.ascontiguousarray(g[k][...][o]).tobytes()
    return out


with h5py.File(a_dir + "/granula.h5", "r") as fa, h5py.File(b_dir + "/granula.h5", "r") as fb:
    na, nb = sorted(fa["frames"]), sorted(fb["frames"])
    la, lb = frame(fa["frames"][na[-1]]), frame(fb["frames"][nb[-1]])
    diff = [k for k in la if la[k] != lb[k]]
    print("last frame: %s (t = %r, %d grains): %s" % (
        na[-1], float(fa["frames"][na[-1]].attrs["time"]), fa["frames"][na[-1]]["id"].shape[0],
        "identical" if not diff else "DIFFERS in " + ", ".join(diff)))
    bad += diff
    ca, cb = fa["counters"], fb["counters"]
    same = sorted(ca) == sorted(cb) and all(
        ca[k].dtype == cb[k].dtype and ca[k].shape == cb[k].shape and
        ca[k][...].tobytes() == cb[k][...].tobytes() for k in ca)
    print("/counters (%s; the last row %s): %s" % (
        ", ".join(sorted(ca)), ca["counts"][-1].tolist(), "identical" if same else "DIFFER"))
    bad += [] if same else ["/counters"]
    first = None
    if na != nb:
        first = "the frame lists (%d vs %d)" % (len(na), len(nb))
    for n in na if first is None else []:
        fx, fy = frame(fa["frames"][n]), frame(fb["frames"][n])
        if fx != fy:
            first = n
            break
    print("every frame (%d): %s" % (
        len(na), "identical" if first is None else "first differing " + first))
    bad += [] if first is None else ["frames"]
same = open(a_dir + "/counters.csv", "rb").read() == open(b_dir + "/counters.csv", "rb").read()
print("counters.csv: %s" % ("identical" if same else "DIFFERS"))
bad += [] if same else ["counters.csv"]
with h5py.File(a_dir + "/checkpoint.h5", "r") as fa, \
        h5py.File(b_dir + "/checkpoint.h5", "r") as fb:
    sa, sb = fa["state"].attrs, fb["state"].attrs
    diff = [k for k in sb if k != "skin" and
            np.asarray(sa.get(k)).tobytes() != np.asarray(sb[k]).tobytes()]
    oa = np.argsort(fa["grains/field_00"][...], kind="stable")
    ob = np.argsort(fb["grains/field_00"][...], kind="stable")
    for k in sorted(fb["grains"]):
        if k not in fa["grains"] or np.ascontiguousarray(fa["grains"][k][...][oa]).tobytes() != \
                np.ascontiguousarray(fb["grains"][k][...][ob]).tobytes():
            diff.append("grains/" + k)
    print("checkpoint.h5 (t = %r): %s" % (
        float(sa["time"]), "identical" if not diff else "DIFFERS in " + ", ".join(diff)))
    bad += diff
print("PASS" if not bad else "FAIL")
EOF
cmp_rc=$?
cat "$work/compare.txt"
verdict=$(tail -1 "$work/compare.txt")
[ $cmp_rc = 0 ] || verdict=FAIL

echo
echo "soak summary ($(date -u +%Y-%m-%d), $exe):"
echo "  wall: budget $wall s; soak $t_soak s (the last restart $(awk -v a="$t_f1" -v b="$t_f0" \
  'BEGIN { printf "%.0f", a - b }') s); reference $t_ref s; to t = $until_t s simulated"
echo "  kills survived: $k (seed $seed, every $kmin-$kmax s; checkpoints every $ckpt s wall)"
echo "  restarts by rank count (the last one included): 1 rank ${by_ranks[1]}," \
  "2 ranks ${by_ranks[2]}, 3 ranks ${by_ranks[3]}"
awk '{ w += $2; if ($2 > mw) mw = $2; n++ }
  $3 != "-" { s += $3; if ($3 > ms) ms = $3; ns++ }
  END { printf "  lost per kill: wall mean %.1f s, max %.1f s; ", w / n, mw
        if (!ns) { printf "simulated unknown (no progress line yet at any kill; total %.1f s wall)\n", w; exit }
        printf "simulated mean %.4f s, max %.4f s (total %.1f s wall, %.3f s simulated", s / ns, ms, w, s
        if (ns < n) printf "; simulated over the %d of %d kills after a progress line", ns, n
        printf ")\n" }' "$events"
echo "  $verdict"
[ "$verdict" = PASS ]
