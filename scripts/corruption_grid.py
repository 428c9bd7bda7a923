#!/usr/bin/env python3
"""The corruption grid (docs/results/corruption.md): for each shipped log and algorithm, the normalised score on the
clean log (bench/baselines.sh) and on the log corrupted one element at a time in each mode
(bench/corruption.sh), at the same budget and training seeds, with the mean drop per mode.
Lines that are not JSON (an interrupted run's message) are skipped; the latest run of each
cell and seed counts.

usage: corruption_grid.py CORRUPTION_JSONL CLEAN_JSONL [--seeds 0,1,2] [--steps 20000] [--algos iql,riql]"""
import argparse
import json
import statistics
from collections import defaultdict

ELEMENTS = ["obs", "act", "rew", "dyn"]
MODES = ["random", "adversarial"]
LABEL = {"iql": "IQL", "riql": "RIQL", "rcfd": "RCFD", "cql": "CQL", "edac": "EDAC", "bc": "BC"}


def records(path):
    for line in open(path):
        line = line.strip()
        if not line.startswith("{"):
            continue
        yield json.loads(line)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("corruption")
    ap.add_argument("clean")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--algos", default="iql,riql")
    a = ap.parse_args()
    seeds = {int(s) for s in a.seeds.split(",")}
    algos = a.algos.split(",")
    latest = {}
    for r in records(a.clean):
        if r.get("steps") == a.steps and r.get("seed", 0) in seeds and r["algo"] in algos:
            latest[(r["robot"], "clean", "", r["algo"], r["seed"])] = r["final_normalized"]
    for r in records(a.corruption):
        if r.get("steps") == a.steps and r.get("seed", 0) in seeds and r["algo"] in algos:
            latest[(r["robot"], r["mode"], r["element"], r["algo"], r["seed"])] = r["final_normalized"]
    cells = defaultdict(list)
    for (robot, mode, el, algo, _), v in latest.items():
        cells[(robot, mode, el, algo)].append(v)

    def cell(robot, mode, el, algo):
        v = cells.get((robot, mode, el, algo))
        if not v:
            return None, "–"
        m = statistics.mean(v)
        text = f"{m:.1f}" if len(v) == 1 else f"{m:.1f} ± {statistics.pstdev(v):.1f}"
        if len(v) != len(seeds):
            text += f" ({len(v)} seed{'' if len(v) == 1 else 's'})"
        return m, text

    print(f"seeds {a.seeds}, {a.steps} steps; drop = clean minus the mean over the corrupted elements measured")
    print()
    head = ["robot", "algo", "clean"] + [f"{m[:3]}. {e}" for m in MODES for e in ELEMENTS] + [f"drop, {m}" for m in MODES]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    robots = sorted({k[0] for k in cells})
    for robot in robots:
        for algo in algos:
            clean, clean_text = cell(robot, "clean", "", algo)
            row = [robot, LABEL.get(algo, algo), clean_text]
            drops = []
            for mode in MODES:
                vals = []
                for el in ELEMENTS:
                    v, text = cell(robot, mode, el, algo)
                    row.append(text)
                    if v is not None:
                        vals.append(v)
                drops.append(f"{clean - statistics.mean(vals):.1f}" if vals and clean is not None else "–")
            print("| " + " | ".join(row + drops) + " |")


if __name__ == "__main__":
    main()
