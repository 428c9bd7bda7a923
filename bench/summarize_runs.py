#!/usr/bin/env python3
"""Summarises `rcfd train` run folders (each with its log.csv) as a Markdown table: the final
D4RL-normalised evaluation, mean +- std over seeds, the evaluation curve per seed, wall time and
steps/s per run. Folders are named <algo>_<robot>_s<seed> (bench/baselines.sh); unfinished runs
(the log stops before the step count in the folder's config.yaml, or without an evaluation at its
last step) are listed and left out. The log is flushed at checkpoints, so a running job's log can
end on an evaluation step.
    python3 bench/summarize_runs.py runs/bench5k"""
import csv
import glob
import os
import re
import statistics
import sys
from collections import defaultdict


def main(root):
    groups = defaultdict(list)
    for d in sorted(glob.glob(os.path.join(root, "*_s[0-9]*"))):
        m = re.fullmatch(r"(\w+?)_(\w+)_s(\d+)", os.path.basename(d))
        log = os.path.join(d, "log.csv")
        if not m or not os.path.isdir(d):
            continue
        if not os.path.exists(log):
            print(f"unfinished: {d} (no log.csv)", file=sys.stderr)
            continue
        rows = list(csv.DictReader(open(log)))
        evals = [r for r in rows if r.get("eval_normalized")]
        planned = None
        cfg = os.path.join(d, "config.yaml")
        if os.path.exists(cfg):
            for line in open(cfg):
                if line.startswith("# steps: "):
                    planned = int(line.split(":")[1])
        if (not rows or not evals or evals[-1]["step"] != rows[-1]["step"] or
                (planned is not None and int(rows[-1]["step"]) < planned)):
            print(f"unfinished: {d}", file=sys.stderr)
            continue
        algo, robot, seed = m.group(1), m.group(2), int(m.group(3))
        groups[(robot, algo)].append({
            "seed": seed, "steps": int(rows[-1]["step"]), "score": float(evals[-1]["eval_normalized"]),
            "seconds": float(rows[-1]["time_s"]), "curve": [float(r["eval_normalized"]) for r in evals]})
    print("| robot | algo | seeds | steps | normalised score (mean ± std) | eval curves | wall time per run | steps/s |")
    print("|---|---|---|---|---|---|---|---|")
    for (robot, algo), runs in sorted(groups.items()):
        runs.sort(key=lambda r: r["seed"])
        scores = [r["score"] for r in runs]
        sd = statistics.pstdev(scores) if len(scores) > 1 else 0.0
        curves = "; ".join(" / ".join(f"{x:.1f}" for x in r["curve"]) for r in runs)
        secs = [r["seconds"] for r in runs]
        sps = [r["steps"] / r["seconds"] for r in runs]
        print(f"| {robot} | {algo} | {len(runs)} ({', '.join(str(r['seed']) for r in runs)}) | {runs[0]['steps']} "
              f"| {statistics.mean(scores):.1f} ± {sd:.1f} | {curves} | {min(secs):.0f}–{max(secs):.0f} s "
              f"| {min(sps):.1f}–{max(sps):.1f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/bench")
