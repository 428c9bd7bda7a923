#!/usr/bin/env python3
"""I(c; n) and the offline diagnosis of every finished RCFD run of a sweep.

For each RCFD result in RESULTS whose run folder under WORK still holds its model, runs
`rcfd analyze --model <run>/model.rcfd --bag <the log it trained on> --json` (KDE on 100 pairs
with 500 bootstrap resamples, KSG on 1,000 pairs drawn 20 times) and appends one line per run to
OUT (JSON: the run's id and inputs, the analysis). Runs already in OUT are skipped, so the file
grows as the grid does. Then prints a Markdown table of every line in OUT.

  scripts/analyze_sweep.py devel/lib/rcfd_ros/rcfd runs/sweeps/paper \
      docs/results/sweeps/paper.jsonl docs/results/sweeps/paper-analyze.jsonl
"""
import json
import os
import re
import subprocess
import sys
import tempfile


def train_bag(run_dir):
    """The --bag of the run's training command (the first line of its config.yaml)."""
    path = os.path.join(run_dir, "config.yaml")
    with open(path) as f:
        first = f.readline()
    m = re.search(r"--bag (\S+)", first)
    if not m:
        raise SystemExit(f"{path}: first line names no --bag (expected '# resolved by: rcfd train ... --bag X ...')")
    return m.group(1)


def load_lines(path):
    rows = []
    if os.path.exists(path):
        with open(path) as f:
            for n, line in enumerate(f, 1):
                line = line.strip()
                if not line:
                    continue
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError as e:
                    raise SystemExit(f"{path}:{n}: not a JSON line ({e})")
    return rows


def append_line(path, row):
    """Appends one line through a temporary copy and a rename: the file is never half written."""
    old = open(path).read() if os.path.exists(path) else ""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), prefix=".analyze-")
    with os.fdopen(fd, "w") as f:
        f.write(old + json.dumps(row, sort_keys=True) + "\n")
    os.replace(tmp, path)


def main():
    if len(sys.argv) != 5:
        raise SystemExit(__doc__)
    rcfd, work, results, out = sys.argv[1:5]
    if not os.access(rcfd, os.X_OK):
        raise SystemExit(f"{rcfd}: not an executable rcfd binary")
    done = {r["id"] for r in load_lines(out)}
    for r in load_lines(results):
        if r.get("inputs", {}).get("algo") != "rcfd" or r["id"] in done:
            continue
        run_dir = os.path.join(work, "runs", r["id"])
        model = os.path.join(run_dir, "model.rcfd")
        if not os.path.exists(model):
            continue  # finished on another machine: its folder is not here
        bag = train_bag(run_dir)
        cmd = [rcfd, "analyze", "--model", model, "--bag", bag, "--json"]
        p = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
        if p.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}{p.stdout[-2000:]}")
        a = json.loads(p.stdout.strip().splitlines()[-1])
        append_line(out, {"id": r["id"], "inputs": r["inputs"], "commit": r.get("commit"), "analysis": a})
        done.add(r["id"])
        print(f"analysed {r['id']}", file=sys.stderr)
    rows = load_lines(out)
    order = {"hopper": 0, "halfcheetah": 1, "walker2d": 2}
    rows.sort(key=lambda x: (order.get(x["inputs"]["robot"], 9), x["inputs"]["robot"], x["inputs"]["element"],
                             x["inputs"].get("mode", ""), x["inputs"]["seed"]))
    print("| robot | element | mode | seed | KDE, 100 pairs [95 % CI] | KSG, 1,000 pairs [95 % range of 20 draws] | "
          "spread of c / n | decoder sensitivity to n |")
    print("|---|---|---|---|---|---|---|---|")
    for x in rows:
        i, mi = x["inputs"], x["analysis"]["mutual_information"]
        k = mi["ksg_large"]
        rng = f" [{k['range95'][0]:.2f}, {k['range95'][1]:.2f}]" if "range95" in k else ""
        fs = x["analysis"].get("feature_spread", {})
        spread = f"{fs['c_mean']:.2f} / {fs['n_mean']:.2f}" if "c_mean" in fs else "–"
        sens = x["analysis"].get("decoder_sensitivity_to_n")
        sens_s = f"{sens:.2f}" if sens is not None else "–"
        mode = i.get("mode", "") if i["element"] != "none" else ""
        print(f"| {i['robot']} | {i['element']} | {mode} | {i['seed']} | "
              f"{mi['nats']:.2f} [{mi['ci95'][0]:.2f}, {mi['ci95'][1]:.2f}] | {k['nats']:.2f}{rng} | {spread} | {sens_s} |")


if __name__ == "__main__":
    main()
