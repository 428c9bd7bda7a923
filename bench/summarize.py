#!/usr/bin/env python3
"""Summarises runs/bench/results.jsonl (one `rcfd train --json` line per run) as a Markdown table:
final D4RL-normalised score mean +- std over seeds, steps, wall time and steps/s per run."""
import json
import statistics
import sys
from collections import defaultdict


def main(path):
    groups = defaultdict(list)
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line:
                r = json.loads(line)
                groups[(r["robot"], r["algo"])].append(r)
    print("| robot | algo | seeds | steps | normalised score (mean ± std) | wall time per run | steps/s |")
    print("|---|---|---|---|---|---|---|")
    for (robot, algo), runs in sorted(groups.items()):
        scores = [r["final_normalized"] for r in runs]
        sd = statistics.pstdev(scores) if len(scores) > 1 else 0.0
        secs = statistics.mean(r["seconds"] for r in runs)
        sps = statistics.mean(r["steps_per_s"] for r in runs)
        print(f"| {robot} | {algo} | {len(runs)} | {runs[0]['steps']} | {statistics.mean(scores):.1f} ± {sd:.1f} "
              f"| {secs:.0f} s | {sps:.0f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/bench/results.jsonl")
