#!/usr/bin/env python3
"""The RCFD results table (docs/results/rcfd.md) from bench/corruption.sh's results.jsonl: one row per robot and
corrupted element, one column per algorithm, final normalised score (mean over seeds; the latest
run of each robot/element/algorithm/seed counts), plus the mean row as in the paper's Table 1.
RCFD is scored as served (through its runtime's diagnosis and repair); runs that also report the
score with the runtime's repair off (final_unrepaired_normalized) get a column of their own, which
is not a competitor (no bold).

usage: rcfd_table.py runs/corruption/results.jsonl [mode]"""
import json
import statistics
import sys
from collections import defaultdict


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    mode = sys.argv[2] if len(sys.argv) > 2 else "random"
    latest = {}
    for line in open(sys.argv[1]):
        if not line.strip():
            continue
        r = json.loads(line)
        if r.get("mode") != mode:
            continue
        latest[(r["robot"], r["element"], r["algo"], r.get("seed", 0))] = r["final_normalized"]
        if r["algo"] == "rcfd":
            # an older run without the unrepaired score must not leave a stale one behind
            key = (r["robot"], r["element"], "rcfd_off", r.get("seed", 0))
            if "final_unrepaired_normalized" in r:
                latest[key] = r["final_unrepaired_normalized"]
            else:
                latest.pop(key, None)
    cells = defaultdict(list)
    for (robot, el, algo, _), v in latest.items():
        cells[(robot, el, algo)].append(v)
    algos = [a for a in ("iql", "riql", "rcfd", "rcfd_off") if any(k[2] == a for k in cells)]
    label = {"iql": "IQL", "riql": "RIQL", "rcfd": "RCFD", "rcfd_off": "RCFD, runtime repair off"}
    rows = sorted({(k[0], k[1]) for k in cells}, key=lambda x: (x[0], ["obs", "act", "rew", "dyn"].index(x[1])))
    print("| robot | element | " + " | ".join(label[a] for a in algos) + " |")
    print("|---|---|" + "---|" * len(algos))
    col = defaultdict(list)
    for robot, el in rows:
        out = []
        vals = {a: cells.get((robot, el, a)) for a in algos}
        complete = all(v for a, v in vals.items() if a != "rcfd_off")
        best = max((statistics.mean(v) for a, v in vals.items() if v and a != "rcfd_off"), default=None)
        for a in algos:
            v = vals[a]
            if not v:
                out.append("–")
                continue
            m = statistics.mean(v)
            s = f"{m:.1f}" + (f" ± {statistics.pstdev(v):.1f}" if len(v) > 1 else "")
            out.append(f"**{s}**" if m == best and a != "rcfd_off" else s)
            if complete:
                col[a].append(m)
        print(f"| {robot} | {el} | " + " | ".join(out) + " |")
    if col:
        n = len(col["iql"]) if "iql" in col else len(next(iter(col.values())))
        means = [f"{statistics.mean(col[a]):.1f}" + ("" if len(col[a]) == n else f" ({len(col[a])} rows)") if col[a] else "–"
                 for a in algos]
        print(f"| mean ({n} rows) | | " + " | ".join(means) + " |")


if __name__ == "__main__":
    main()
