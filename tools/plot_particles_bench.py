#!/usr/bin/python3
"""Plots the CSV written by `spatia particles bench` into one PNG.

Panels (each drawn only when its sweep is in the CSV):
  n      ms per frame vs N, one line per backend and thread count, with the 60 FPS line
  grid   ms per frame vs grid size, one line per backend
  ratio  ms per frame and overlap vs cell size / particle diameter, one line per backend
  block  ms per frame vs GPU threads a block, one line per backend
A CSV with none of these sweeps (only maxn, say) is an error, not an empty picture.
Usage: plot_particles_bench.py BENCH.csv OUT.png   (Debian: python3-matplotlib)
"""
import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def by_backend(rows):
    """The rows grouped by backend, in the order the backends first appear."""
    groups = {}
    for r in rows:
        groups.setdefault(r["backend"], []).append(r)
    return groups.items()


def main(path, out):
    rows = list(csv.DictReader(open(path, newline="")))
    if not rows:
        sys.exit(f"{path}: no rows")
    sweeps = [s for s in ("n", "grid", "ratio", "block") if any(r["sweep"] == s for r in rows)]
    maxn = [r for r in rows if r["sweep"] == "maxn"]
    if not sweeps:
        sys.exit(f"{path}: no n, grid, ratio or block sweep to plot")
    panels = len(sweeps)
    fig, axes = plt.subplots(1, panels, figsize=(6.2 * panels, 4.6), squeeze=False)
    axes = axes[0]
    for ax, sweep in zip(axes, sweeps):
        sel = [r for r in rows if r["sweep"] == sweep]
        if sweep == "n":
            lines = defaultdict(list)
            for r in sel:
                lines[(r["backend"], int(r["threads"]))].append((int(r["n"]), float(r["ms_per_frame"])))
            for (backend, threads), pts in sorted(lines.items()):
                pts.sort()
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o",
                        label=f"{backend}, {threads} thread{'s' if threads > 1 else ''}")
            for r in maxn:
                ax.plot([int(r["n"])], [float(r["ms_per_frame"])], marker="*", markersize=14,
                        color="black", linestyle="none")
            ax.axhline(1000.0 / 60.0, color="grey", linestyle="--", linewidth=1, label="60 FPS")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("particles N")
            ax.set_ylabel("ms per frame (median)")
            ax.set_title(f"time per frame, {sel[0]['scene']} scene, {sel[0]['substeps']} substeps"
                         + ("\n(* largest N at 60 FPS, world scaled)" if maxn else ""))
            ax.legend(fontsize=8)
        elif sweep == "grid":
            for backend, rs in by_backend(sel):
                pts = sorted((int(r["grid_cols"]), float(r["ms_per_frame"])) for r in rs)
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=backend)
            ax.set_xlabel("grid cells across (square grid)")
            ax.set_ylabel("ms per frame")
            ax.set_yscale("log")
            ax.set_title(f"grid-size sweep, N={sel[0]['n']}, {sel[0]['threads']} thread(s)")
            ax.legend(fontsize=8)
        elif sweep == "ratio":
            ax2 = ax.twinx()
            for backend, rs in by_backend(sel):
                pts = sorted((float(r["cell_over_d"]), float(r["ms_per_frame"]),
                              float(r["mean_pen_over_d"])) for r in rs)
                line, = ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o",
                                label=f"{backend}: ms per frame")
                ax2.plot([p[0] for p in pts], [p[2] for p in pts], marker="s", linestyle=":",
                         color=line.get_color(), label=f"{backend}: mean pen / d")
            ax.set_xlabel("cell size / particle diameter")
            ax.set_ylabel("ms per frame (solid)")
            ax.set_yscale("log")
            ax2.set_ylabel("mean penetration / diameter (dotted)")
            ax.set_title(f"cell/particle size sweep, N={sel[0]['n']}")
            ax.legend(fontsize=8, loc="upper left")
        elif sweep == "block":
            for backend, rs in by_backend(sel):
                pts = sorted((int(r["gpu_block"]), float(r["ms_per_frame"])) for r in rs)
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=backend)
            ax.set_xscale("log", base=2)
            ax.set_yscale("log")
            ax.set_xlabel("GPU threads a block")
            ax.set_ylabel("ms per frame")
            ax.set_title(f"block-size sweep, N={sel[0]['n']}")
            ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
