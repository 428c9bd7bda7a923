#!/usr/bin/env python3
"""Summarises bench/lambda_sweep.sh's results.jsonl: per lambda, per value, the normalised score
(mean and spread over seeds) and the last repair's observation F1."""
import json
import statistics
import sys
from collections import defaultdict

DEFAULT = {"lambda_cause": 0.5, "lambda_contrastive": 0.5, "lambda_consistency": 0.7}


def obs_f1(r):
    for e in r.get("repair", []):
        if e["element"] == "observation":
            return e["f1"]
    return float("nan")


def main(path):
    rows = [json.loads(line) for line in open(path) if line.strip()]
    cells = defaultdict(list)
    for r in rows:
        off = [k for k in DEFAULT if abs(r[k] - DEFAULT[k]) > 1e-9]
        # the default point belongs to every sweep of its schedule; the staged schedule's once
        keys = off if off else (list(DEFAULT) if r["schedule"] == "joint" else ["lambda_consistency"])
        for k in keys:
            cells[(r["schedule"], k, r[k])].append(r)
    print("| schedule | lambda | value | seeds | normalised score (mean ± std) | obs F1 of the last repair | steps/s |")
    print("|---|---|---|---|---|---|---|")
    for (sched, k, v), rs in sorted(cells.items()):
        sc = [r["final_normalized"] for r in rs]
        sd = statistics.pstdev(sc) if len(sc) > 1 else 0.0
        f1 = statistics.mean(obs_f1(r) for r in rs)
        sps = statistics.mean(r["steps_per_s"] for r in rs)
        mark = " (default)" if abs(v - DEFAULT[k]) < 1e-9 else ""
        print(f"| {sched} | {k} | {v:g}{mark} | {len(rs)} | {statistics.mean(sc):.1f} ± {sd:.1f} | {f1:.3f} | {sps:.0f} |")


if __name__ == "__main__":
    main(sys.argv[1])
