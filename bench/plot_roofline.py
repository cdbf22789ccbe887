#!/usr/bin/python3
"""Roofline figure of the contact loop from bench/results/roofline.csv (written by
bench/roofline): the triad bandwidth roof, the scalar / SSE2 / AVX2 / AVX-512 mul+add peaks, and the
loop's point (arithmetic intensity, GFLOP/s). Writes bench/results/roofline.png.
Usage (repo root): /usr/bin/python3 bench/plot_roofline.py"""
import csv
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
RES = os.path.join(HERE, "results")


def main():
    with open(os.path.join(RES, "roofline.csv")) as f:
        q = {row["quantity"]: float(row["value"]) for row in csv.DictReader(f)}
    bw = q["triad_GBs"]
    ai = np.logspace(-2, 2, 200)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    top = max(q.get(k, 0) for k in ("peak_scalar_GFLOPs", "peak_sse2_GFLOPs", "peak_avx2_GFLOPs", "peak_avx512_GFLOPs"))
    ax.loglog(ai, np.minimum(ai * bw, top), "k-", lw=1, label="triad %.0f GB/s" % bw)
    for key, name, style in (("peak_scalar_GFLOPs", "scalar", ":"), ("peak_sse2_GFLOPs", "SSE2 (this build)", "--"),
                             ("peak_avx2_GFLOPs", "AVX2, no FMA", "-."),
                             ("peak_avx512_GFLOPs", "AVX-512, no FMA", (0, (5, 1)))):
        if q.get(key, 0) > 0:
            ax.loglog(ai, np.minimum(ai * bw, q[key]), linestyle=style, lw=1.2, label="%s %.1f GFLOP/s" % (name, q[key]))
    ax.loglog([q["intensity"]], [q["loop_GFLOPs"]], "ro", ms=8,
              label="contact loop %.2f GFLOP/s at %.2f flop/B" % (q["loop_GFLOPs"], q["intensity"]))
    ax.set_xlabel("arithmetic intensity (flop / byte)")
    ax.set_ylabel("GFLOP/s (one core)")
    ax.set_title("Contact loop, 3D bed of %d balls (%.1f contacts/ball)" % (q["balls"], 2 * q["contacts"] / q["balls"]))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    out = os.path.join(RES, "roofline.png")
    fig.savefig(out, dpi=110)
    print("png:", out)


if __name__ == "__main__":
    main()
