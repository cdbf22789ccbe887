#!/usr/bin/env python3
"""A communication model of granula's strong scaling, from the program's own counters.

  /usr/bin/python3 bench/scaling_model.py [--n 100000] [--ranks 2,4,8,16,32,64]
      [--decompositions slabs,metis] [--integrator verlet] [--steps 40,200]
      [--latency 1.5e-6] [--bandwidth 12.5e9] [--ghost-cost 0.5] [--reductions R]
      [--rebuild-every K] [--protocol sparse|alltoall]
      [--predict-ranks 16,64,256,1000] [--predict-n 1e6,1e7,1e8] [--no-check]
      [--from-counts bench/results/scaling_counts.json]

1. Counts (not times). The bed of bench/bed3d.py (N balls in a box, `_bedlib.mono_bed`) runs at
   each rank count, oversubscribed on this machine, for two step counts S1 < S2; the run
   summary's 'domain:' and 'comm per step' lines give, per step and as the maximum over the
   ranks: the ghosts, the point-to-point messages and their bytes, the reductions (allreduce,
   broadcast, allgather, barriers: latency-bound), the sparse exchanges of the rebuilds
   (migration and ghost building) and the imbalance. Each per-step figure is the difference
   of the two runs, (c(S2) - c(S1)) / (S2 - S1), so the loop's start cancels.
2. Compute. t_c, the time of one grain-step on one core, from two 1-rank runs of the same bed
   (the difference of their loop times). A ghost costs ghost_cost * t_c of compute (its share
   of the pairs that cross the boundary, evaluated on both sides, and its packing; 0.5 by
   default, a stated assumption that the 2-rank check below tests).
3. Network. A message costs latency + bytes / bandwidth; the ghost refresh's messages of one
   rank go out together, so a refresh costs m latencies + its bytes / bandwidth; a reduction
   2 ceil(log2 P) latencies (recursive doubling, down and up). The defaults (1.5 us,
   12.5 GB/s) are a 100 Gb/s InfiniBand-class network; give yours.
4. The model of a step at P ranks:
     T(P) = t_c N/P I + ghost_cost t_c G + u (m lat + b / bw) + R 2 ceil(log2 P) lat + rebuild / K
   (I the imbalance, G the ghosts a rank, u refreshes a step (Verlet 1, RK2 2) of m messages
   and b bytes, R reductions a step), and the efficiency E = t_c N / (P T(P)). The settled bed
   rebuilds rarely (the counts say how often: 'exchanges'); a flowing scene every K steps
   (--rebuild-every: the seed tray rebuilds every ~180 steps, a fast flow every ~20-50). A
   rebuild's cost: with the sparse exchanges granula makes (--protocol sparse), 2 exchanges of
   a barrier and m messages each, and the ghosts' records (2 b); with MPI_Alltoall(v), as
   granula did before 2026-12-25 (--protocol alltoall), 5 all-to-alls of P - 1 latencies.
   Larger beds are the same bed scaled in every direction (N^(1/3) a side): slab ghosts grow as
   the slab's face (N^(2/3)) and do not shrink with P, a slab must stay at least one column
   of balls thick (P <= columns along x) and holds whole planes of the lattice (imbalance
   ceil(c/P) / (c/P) for c planes, as measured); METIS ghosts follow the part's surface,
   c (N/P)^(2/3), with c fitted to the counts at the most ranks measured, and its message count
   is the largest measured one. Where (N, P) is one measured (--n, --ranks), the counts
   themselves are used.
5. Check (unless --no-check): the model at 2 ranks with this machine's network (bench/net_probe:
   latency, bandwidth and allreduce time, measured in the same invocation) against 2-rank runs
   here, not oversubscribed: s/step and the halo exchange's share.

It prints the measured counts, the fitted constants, the check, and the predicted efficiency
with the share of each term at every (N, P, decomposition), and names the first limiter: the
largest term after compute. CSV: bench/results/scaling_model.csv (--csv); the counts and t_c go to
bench/results/scaling_counts.json, from which --from-counts predicts again (another network,
--ghost-cost, --reductions, --rebuild-every, --protocol) without running anything; a what-if
writes a CSV only where --csv names one.
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bedlib as B  # noqa: E402
import _mpilib as L  # noqa: E402

COMM = L.COMM
PROBE = re.compile(r"latency_s=(\S+) bandwidth_Bps=(\S+) allreduce_s=(\S+)")


def counts(exe, case, ranks, steps, mpirun):
    """The per-step counts of a run of `steps` steps, multiplied back to totals."""
    r = L.run_case(exe, case, ranks, steps, mpirun)
    c = COMM.search(r["text"])
    if not c:
        raise SystemExit("no 'comm per step' line in the run's summary (ranks %d): is granula older than "
                         "bench/scaling_model.py?\n%s" % (ranks, r["text"][-2000:]))
    n = r["steps"]
    tot = [float(c.group(k)) * n for k in range(1, 6)]
    return dict(steps=n, reductions=tot[0], exchanges=tot[1], exchange_bytes=tot[2], messages=tot[3],
                message_bytes=tot[4],
                ghosts=r["ghosts_max"], ghosts_mean=r["ghosts_mean"], imbalance=r["max_imbalance"],
                s_per_step=r["s_per_step"], halo_share=r["halo_share"], wall=r["s_per_step"] * n)


def per_step(c1, c2):
    d = c2["steps"] - c1["steps"]
    out = {k: (c2[k] - c1[k]) / d for k in ("reductions", "exchanges", "exchange_bytes", "messages", "message_bytes")}
    out.update(ghosts=c2["ghosts"], ghosts_mean=c2["ghosts_mean"], imbalance=max(c2["imbalance"], 1.0))
    out["s_per_step"] = (c2["wall"] - c1["wall"]) / d
    out["halo_share"] = c2["halo_share"]
    return out


def probe(mpirun, exe):
    cmd = L.mpirun_prefix(mpirun, 2) + [exe]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    m = PROBE.search(p.stdout)
    if p.returncode != 0 or not m:
        raise SystemExit("net_probe failed: %s\n%s" % (" ".join(cmd), p.stdout + p.stderr))
    return float(m.group(1)), float(m.group(2)), float(m.group(3))


def step_time(t_c, gcost, n, P, imb, ghosts, upd, msgs, mbytes, red, lat, bw, allreduce=None, rebuild_every=0,
              protocol="sparse"):
    """The model's terms of one step at P ranks (seconds): compute, ghosts, halo, reductions,
    rebuilds. msgs / mbytes: of one refresh; allreduce: a measured reduction time (else
    2 ceil(log2 P) latencies); rebuild_every: K (0: none beyond the counts)."""
    red_t = allreduce if allreduce is not None else 2 * math.ceil(math.log2(max(P, 2))) * lat
    rebuild = 0.0
    if rebuild_every > 0:
        if protocol == "sparse":
            rebuild = 2 * (red_t + msgs * lat) + 2 * mbytes / bw
        else:
            rebuild = 5 * (P - 1) * lat + 2 * mbytes / bw
        rebuild /= rebuild_every
    return dict(compute=t_c * n / P * imb, ghosts=gcost * t_c * ghosts, halo=upd * (msgs * lat + mbytes / bw),
                reductions=red * red_t, rebuilds=rebuild)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100000, choices=sorted(k for k in B.SIZES if k > 8))
    ap.add_argument("--ranks", default="2,4,8,16,32,64")
    ap.add_argument("--decompositions", default="slabs,metis")
    ap.add_argument("--integrator", default="verlet")
    ap.add_argument("--steps", default="40,200", help="S1,S2: the two runs' step counts")
    ap.add_argument("--latency", type=float, default=1.5e-6)
    ap.add_argument("--bandwidth", type=float, default=12.5e9)
    ap.add_argument("--ghost-cost", type=float, default=0.5)
    ap.add_argument("--reductions", type=float, default=None,
                    help="reductions a step in the predictions instead of the measured count (what if)")
    ap.add_argument("--rebuild-every", type=float, default=0,
                    help="a rebuild every K steps in the predictions (what if; default 0: the counts' own)")
    ap.add_argument("--protocol", choices=("sparse", "alltoall"), default="sparse",
                    help="a rebuild's exchanges: sparse (granula now) or MPI_Alltoall(v) (before 2026-12-25)")
    ap.add_argument("--predict-ranks", default="16,64,256,1000")
    ap.add_argument("--predict-n", default="1e6,1e7,1e8")
    ap.add_argument("--mpirun", default="mpirun --oversubscribe")
    ap.add_argument("--granula", default=None)
    ap.add_argument("--no-check", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="t_c and the 2-rank check: medians of this many runs")
    ap.add_argument("--csv", default=None,
                    help="under bench/results/ (default scaling_model.csv; with --from-counts: none unless given)")
    ap.add_argument("--save-counts", default="scaling_counts.json", help="under bench/results/")
    ap.add_argument("--from-counts", default=None,
                    help="predict from counts saved by an earlier run (no runs, no check)")
    a = ap.parse_args()
    exe = a.granula or L.find_exe("granula", "GRANULA")
    s1, s2 = [int(s) for s in a.steps.split(",")]
    ranks = [int(r) for r in a.ranks.split(",")]
    decs = a.decompositions.split(",")
    tmp = tempfile.mkdtemp(prefix="granula-scaling-model-")
    bed = B.mono_bed(a.n)
    nx, ny, nz = B.SIZES[a.n]
    base = B.granula_case(bed, os.path.join(tmp, "bed.toml"), integrator=a.integrator)
    upd = 2 if a.integrator in ("rk2", "rk2_adaptive") else 4 if a.integrator == "rk4" else 1
    print("# scaling model: %s, the %d-ball bed (%d x %d x %d), %s; load average %s; %d cores visible"
          % (exe, bed.n, nx, ny, nz, a.integrator, " ".join(L.load()), os.cpu_count()))

    meas = {}
    if a.from_counts:
        with open(a.from_counts) as f:
            saved = json.load(f)
        if saved["n"] != a.n or saved["integrator"] != a.integrator:
            raise SystemExit("%s holds the %d-ball bed with %s: give --n %d --integrator %s" % (
                a.from_counts, saved["n"], saved["integrator"], saved["n"], saved["integrator"]))
        t_c = saved["t_c"]
        meas = {(m["decomposition"], m["ranks"]): m for m in saved["counts"]}
        ranks = sorted(set(P for (_, P) in meas))
        decs = [d for d in decs if any(d == k for (k, _) in meas)]
        a.no_check = True
        print("t_c = %.4g s a grain-step, and the counts, from %s" % (t_c, a.from_counts))
    else:
        # 2. compute: one core
        tcs = []
        for _ in range(a.repeat):
            r1 = B.run_granula(exe, base, s1)
            r2 = B.run_granula(exe, base, s2)
            tcs.append((r2["seconds"] - r1["seconds"]) / (s2 - s1) / bed.n)
        t_c = L.median(tcs)
        print("t_c = %.4g s a grain-step (1 rank, %d - %d steps, the median of %s)" % (
            t_c, s2, s1, ", ".join("%.4g" % x for x in tcs)))
        # 1. counts, oversubscribed
        for dec in decs:
            case = L.variant(base, ["decomposition=%s" % dec], tmp)
            for P in ranks:
                c1 = counts(exe, case, P, s1, a.mpirun)
                c2 = counts(exe, case, P, s2, a.mpirun)
                m = per_step(c1, c2)
                m.update(decomposition=dec, ranks=P, msgs=m["messages"] / upd, mbytes=m["message_bytes"] / upd)
                meas[(dec, P)] = m
                print("  measured %-5s P=%-3d ghosts %-7.0f messages %.2f  bytes %.4g  reductions %.3f  exchanges "
                      "%.4f" % (dec, P, m["ghosts"], m["msgs"], m["mbytes"], m["reductions"], m["exchanges"]),
                      flush=True)
        os.makedirs(L.RESULTS, exist_ok=True)
        saved_path = os.path.join(L.RESULTS, a.save_counts)
        with open(saved_path, "w") as f:
            json.dump(dict(n=a.n, integrator=a.integrator, t_c=t_c, granula=exe, counts=list(meas.values())), f,
                      indent=1)
        print("counts saved: %s (--from-counts reads them)" % saved_path)
    hdr = ["decomposition", "ranks", "owned/rank", "ghosts (max)", "imbalance", "messages/refresh", "bytes/refresh",
           "reductions/step", "exchanges/step", "exchange bytes/step"]
    rows = [[dec, P, bed.n // P, m["ghosts"], m["imbalance"], m["msgs"], m["mbytes"], m["reductions"],
             m["exchanges"], m["exchange_bytes"]] for (dec, P), m in sorted(meas.items())]
    print()
    L.print_table(hdr, rows)

    # Fitted constants.
    bytes_per_ghost = []
    for m in meas.values():
        if m["ghosts"] > 0:
            bytes_per_ghost.append(m["mbytes"] / max(m["ghosts"], 1))
    bpg = L.median(bytes_per_ghost) if bytes_per_ghost else 72.0
    red = max(m["reductions"] for m in meas.values())
    red_model = a.reductions if a.reductions is not None else red
    exch = max(m["exchanges"] for m in meas.values())
    fit = {}
    if "slabs" in decs:
        # slab ghosts: layers of the face (ny nz balls a layer), both sides
        small = [m["ghosts"] / (ny * nz) for (d, P), m in meas.items() if d == "slabs" and 2 * P <= nx]
        fit["slab_layers"] = L.median(small) if small else 3.0
    if "metis" in decs:
        # (at the most ranks measured: the parts are then most like compact blocks, whose six
        # faces all border other parts; the constant grows with P below that)
        pm = max(P for (d, P) in meas if d == "metis")
        fit["metis_c"] = meas[("metis", pm)]["ghosts"] / (bed.n / pm) ** (2.0 / 3)
        fit["metis_msgs"] = max(m["msgs"] for (d, P), m in meas.items() if d == "metis")
        fit["metis_imb"] = max(m["imbalance"] for (d, P), m in meas.items() if d == "metis")
    print("\nfitted: %.1f bytes a ghost a refresh; %.3f reductions and %.4g sparse exchanges a step (%s); %s"
          % (bpg, red, exch, "a rebuild every %.0f steps" % (2 / exch) if exch > 0 else "no rebuild in the steps counted",
             ", ".join("%s %.4g" % kv for kv in fit.items())))
    if "metis_c" in fit:
        print("  METIS ghosts / (N/P)^(2/3) at each P: %s" % ", ".join(
            "%d: %.3g" % (P, m["ghosts"] / (bed.n / P) ** (2.0 / 3)) for (d, P), m in sorted(meas.items())
            if d == "metis"))

    # 5. the check at 2 ranks, this machine's network
    if not a.no_check and 2 in ranks:
        lat, bw, ar = probe("mpirun", L.find_exe("net_probe", "GRANULA_NET_PROBE"))
        print("\ncheck at 2 ranks (this machine: latency %.3g s, bandwidth %.3g B/s, allreduce %.3g s, from "
              "bench/net_probe):" % (lat, bw, ar))
        for dec in decs:
            case = L.variant(base, ["decomposition=%s" % dec], tmp)
            reps = [per_step(counts(exe, case, 2, s1, "mpirun"), counts(exe, case, 2, s2, "mpirun"))
                    for _ in range(a.repeat)]
            m = dict(reps[0])
            m["s_per_step"] = L.median([r["s_per_step"] for r in reps])
            m["halo_share"] = L.median([r["halo_share"] for r in reps])
            t = step_time(t_c, a.ghost_cost, bed.n, 2, m["imbalance"], m["ghosts"], upd, m["messages"] / upd,
                          m["message_bytes"] / upd, m["reductions"], lat, bw, ar)
            T = sum(t.values())
            comm = t["halo"] + t["reductions"] + t["rebuilds"]
            # The ghost cost the run implies: what its step spends beyond the owned grains' compute
            # and the halo exchange's measured time, a ghost.
            implied = (m["s_per_step"] * (1 - m["halo_share"]) - t["compute"]) / (t_c * max(m["ghosts"], 1))
            # (below 0: the step is within the owned grains' compute, the ghost term within the noise)
            implied = "%.2f t_c" % implied if implied >= 0 else "not resolved (the ghost term is within the noise)"
            print("  %-5s predicted %.4g s/step (compute %.4g, ghosts %.4g, halo + reductions %.4g); measured %.4g "
                  "s/step (median of %d; %.3gx the prediction), halo exchange %.1f%% of it measured (packing, waiting for the "
                  "slower rank included), %.1f%% predicted; the ghost cost it implies: %s"
                  % (dec, T, t["compute"], t["ghosts"], comm, m["s_per_step"], a.repeat, m["s_per_step"] / T,
                     100 * m["halo_share"], 100 * comm / T, implied))

    # 4. predictions
    preds = sorted(set(int(float(x)) for x in a.predict_n.split(",")))
    pranks = sorted(set(int(x) for x in a.predict_ranks.split(",")))
    print("\npredicted efficiency (network: latency %.3g s, bandwidth %.3g B/s; %s; %.3g reductions a step%s; %s; "
          "ghost cost %.3g t_c):" % (
              a.latency, a.bandwidth, a.integrator, red_model, " (--reductions)" if a.reductions is not None else "",
              "a rebuild every %g steps, %s exchanges" % (a.rebuild_every, a.protocol) if a.rebuild_every > 0
              else "the counts' rebuilds", a.ghost_cost))
    hdr = ["N", "decomposition", "ranks", "balls/rank", "ghosts/rank", "efficiency", "compute", "ghosts", "halo",
           "reductions", "rebuilds", "first limiter"]
    rows = []
    for n in preds:
        scale = (n / bed.n) ** (1.0 / 3)
        cols = nx * scale
        face = ny * nz * scale ** 2
        for dec in decs:
            for P in pranks:
                if dec == "slabs":
                    if P > cols:
                        rows.append([n, dec, P, n // P, "-", "-", "-", "-", "-", "-", "-",
                                     "slabs thinner than a ball (%.0f columns)" % cols])
                        continue
                    G = fit["slab_layers"] * face
                    thick = cols / P
                    msgs = 2 * math.ceil(fit["slab_layers"] / 2 / thick) if P > 2 else 1
                    # a slab holds whole planes of the lattice (the measured imbalance is this:
                    # 1.04, 1.12, 1.28 at 4, 8, 16 slabs of 50 planes)
                    imb = math.ceil(thick) / thick
                else:
                    G = fit["metis_c"] * (n / P) ** (2.0 / 3)
                    msgs = fit["metis_msgs"]
                    imb = fit["metis_imb"]
                mbytes = G * bpg
                if n == bed.n and (dec, P) in meas:  # (measured at this size: the counts themselves)
                    m = meas[(dec, P)]
                    G, msgs, imb, mbytes = m["ghosts"], m["msgs"], m["imbalance"], m["mbytes"]
                t = step_time(t_c, a.ghost_cost, n, P, imb, G, upd, msgs, mbytes, red_model, a.latency, a.bandwidth,
                              rebuild_every=a.rebuild_every, protocol=a.protocol)
                T = sum(t.values())
                E = t_c * n / (P * T)
                rest = {k: v for k, v in t.items() if k != "compute"}
                first = max(rest, key=rest.get)
                rows.append([n, dec, P, n // P, round(G), E] + [t[k] / T for k in
                                                                ("compute", "ghosts", "halo", "reductions",
                                                                 "rebuilds")] + [first])
    L.print_table(hdr, rows)
    csv_name = a.csv or (None if a.from_counts else "scaling_model.csv")
    path = L.write_csv(csv_name, hdr, rows) if csv_name else "none (--from-counts: give --csv to write one)"
    print("\nshares: each term's part of the predicted step; CSV: %s" % path)


if __name__ == "__main__":
    main()
