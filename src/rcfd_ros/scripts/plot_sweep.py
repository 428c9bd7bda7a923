#!/usr/bin/env python3
"""Plots of a sweep (the data `rcfd sweep report` writes for each of a spec's plots): learning
curves, or a final metric against an axis such as the corruption rate or a loss weight; one
panel per value of the plot's `panels` axes, one line per value of its `series` axis, the mean
over seeds with a band of one standard deviation; or (kind bar) one bar per value of an axis,
the mean over seeds with an error bar of one standard deviation.

usage: plot_sweep.py curves.json out.png
Needs Debian's python3-matplotlib."""
import json
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    with open(sys.argv[1]) as f:
        data = json.load(f)
    panels = data.get("panels", [])
    if not panels:
        sys.exit(f"{sys.argv[1]}: no results to plot yet")
    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    bar = data.get("kind") == "bar"
    width_per_panel = max(4.2, 1.0 * len(data.get("xticklabels", [])) + 1.8) if bar else 4.2
    fig, axes = plt.subplots(rows, cols, figsize=(width_per_panel * cols, 3.4 * rows), squeeze=False)
    for ax, panel in zip(axes.flat, panels):
        if bar:
            labels = data.get("xticklabels", [])
            width = 0.8 / max(1, len(panel["series"]))
            for k, s in enumerate(panel["series"]):
                xs = [x - 0.4 + width * (k + 0.5) for x in s["step"]]
                ax.bar(xs, s["mean"], width, yerr=s["std"], capsize=3, label=f"{s['name']} (n={max(s['n'])})")
                for x, m in zip(xs, s["mean"]):
                    ax.annotate(f"{m:.1f}", (x, m), ha="center", va="bottom", fontsize=7,
                                xytext=(0, 2), textcoords="offset points")
            ax.set_xticks(range(len(labels)))
            ax.set_xticklabels(labels, rotation=20, ha="right", fontsize=8)
            n = max(max(s["n"]) for s in panel["series"])
            ax.set_title(f"{panel['title']} (mean ± std over up to {n} seeds)".strip(), fontsize=9)
            ax.set_xlabel(data.get("xlabel", ""))
            ax.set_ylabel(data.get("ylabel", ""))
            ax.grid(alpha=0.3, axis="y")
            if len(panel["series"]) > 1:
                ax.legend(fontsize=7)
            continue
        for s in panel["series"]:
            lo = [m - d for m, d in zip(s["mean"], s["std"])]
            hi = [m + d for m, d in zip(s["mean"], s["std"])]
            (line,) = ax.plot(s["step"], s["mean"], marker="o", ms=3, label=f"{s['name']} (n={max(s['n'])})")
            ax.fill_between(s["step"], lo, hi, color=line.get_color(), alpha=0.2)
        ax.set_title(panel["title"], fontsize=9)
        ax.set_xlabel(data.get("xlabel", "gradient steps"))
        ax.set_ylabel(data.get("ylabel", ""))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    if data.get("title"):
        fig.suptitle(data["title"])
    fig.tight_layout()
    fig.savefig(sys.argv[2], dpi=110)


if __name__ == "__main__":
    main()
