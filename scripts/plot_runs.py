#!/usr/bin/env python3
"""Learning curves from rcfd run folders.

    /usr/bin/python3 scripts/plot_runs.py runs/iql_hopper_s0 runs/iql_hopper_s1 ... -o curves.png

Each run folder holds log.csv from `rcfd train`. Runs whose folder names differ only by a
trailing `_s<seed>` are grouped: their mean is drawn with a band of +-1 std. Needs Debian's
python3-matplotlib (`RCFD_BENCH_DEPS=1 bash scripts/deps.sh`)."""
import argparse
import csv
import pathlib
import re
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_curve(run: pathlib.Path):
    path = run / "log.csv"
    if not path.exists():
        sys.exit(f"{run}: no log.csv (is it an rcfd run folder?)")
    steps, scores = [], []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row.get("eval_normalized"):
                steps.append(int(row["step"]))
                scores.append(float(row["eval_normalized"]))
    if not steps:
        sys.exit(f"{path}: no evaluation rows")
    return steps, scores


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=pathlib.Path)
    ap.add_argument("-o", "--out", type=pathlib.Path, default=pathlib.Path("curves.png"))
    ap.add_argument("--title", default="D4RL-normalised score")
    a = ap.parse_args()
    groups = defaultdict(list)
    for run in a.runs:
        groups[re.sub(r"_s\d+$", "", run.name)].append(read_curve(run))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, curves in sorted(groups.items()):
        n = min(len(c[0]) for c in curves)
        steps = curves[0][0][:n]
        ys = [c[1][:n] for c in curves]
        mean = [sum(col) / len(col) for col in zip(*ys)]
        std = [(sum((v - m) ** 2 for v in col) / len(col)) ** 0.5 for col, m in zip(zip(*ys), mean)]
        ax.plot(steps, mean, label=f"{name} ({len(curves)} seed{'s' if len(curves) > 1 else ''})")
        ax.fill_between(steps, [m - s for m, s in zip(mean, std)], [m + s for m, s in zip(mean, std)], alpha=0.2)
    ax.set_xlabel("gradient steps")
    ax.set_ylabel("normalised score")
    ax.set_title(a.title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = a.out.with_name(a.out.name + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    tmp.replace(a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
