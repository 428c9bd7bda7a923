#!/usr/bin/env python3
"""Detection over an episode against the truth, from the per-step trace of
`rcfd eval --model RCFD.rcfd --obs-noise R --trace trace.csv`.

Top panel: for every step, the largest score-to-threshold ratio over the channels (the runtime flags
a channel above 1), with the steps the live corruption hit shaded and the steps it flagged marked.
Below: one panel per channel (all of them, or --channels a,b): the true value, the value received and
the value the policy used (repaired where flagged).

usage: plot_trace.py trace.csv out.png [--episode E] [--channels c1,c2]
Needs Debian's python3-matplotlib."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    args = sys.argv[1:]
    if len(args) < 2:
        sys.exit(__doc__)
    path, out = args[0], args[1]
    episode, wanted = 0, None
    rest = args[2:]
    while rest:
        if rest[0] == "--episode" and len(rest) > 1:
            episode = int(rest[1])
        elif rest[0] == "--channels" and len(rest) > 1:
            wanted = rest[1].split(",")
        else:
            sys.exit("plot_trace.py: unknown argument %s\n%s" % (rest[0], __doc__))
        rest = rest[2:]
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["episode"]) == episode]
    if not rows:
        sys.exit("plot_trace.py: %s has no step of episode %d" % (path, episode))
    channels = [k[len("score:"):] for k in rows[0] if k.startswith("score:")]
    if not channels:
        sys.exit("plot_trace.py: %s has no score:<channel> columns (not an rcfd eval --trace file)" % path)
    if wanted:
        missing = [c for c in wanted if c not in channels]
        if missing:
            sys.exit("plot_trace.py: %s has no channel %s (it has %s)" % (path, missing[0], ", ".join(channels)))
        channels = wanted
    steps = [int(r["step"]) for r in rows]
    hit = [r["corrupted"] == "1" for r in rows]
    ratio = []
    for r in rows:
        best = 0.0
        for c in [k[len("score:"):] for k in r if k.startswith("score:")]:
            t = float(r["threshold:" + c])
            if t > 0:
                best = max(best, float(r["score:" + c]) / t)
        ratio.append(best)
    flagged = [int(r["flagged"]) > 0 for r in rows]

    cols = 3
    nrow = 1 + (len(channels) + cols - 1) // cols
    fig = plt.figure(figsize=(12, 2.2 * nrow), constrained_layout=True)
    grid = fig.add_gridspec(nrow, cols)
    top = fig.add_subplot(grid[0, :])
    for s, h in zip(steps, hit):
        if h:
            top.axvspan(s - 0.5, s + 0.5, color="tab:red", alpha=0.18, lw=0)
    top.plot(steps, ratio, color="tab:blue", lw=1, label="largest score / threshold")
    top.axhline(1.0, color="k", lw=0.8, ls="--", label="threshold")
    top.scatter([s for s, f in zip(steps, flagged) if f], [1.0] * sum(flagged), marker="|", color="k", s=60,
                label="flagged")
    tp = sum(1 for h, f in zip(hit, flagged) if h and f)
    fp = sum(1 for h, f in zip(hit, flagged) if f and not h)
    fn = sum(1 for h, f in zip(hit, flagged) if h and not f)
    top.set_title("episode %d: %d steps, %d corrupted (shaded), %d flagged; per step precision %.2f, recall %.2f"
                  % (episode, len(steps), sum(hit), sum(flagged), tp / max(1, tp + fp), tp / max(1, tp + fn)))
    top.set_yscale("symlog", linthresh=1.0)
    top.set_xlabel("step")
    top.legend(loc="upper right", fontsize=8)
    for i, c in enumerate(channels):
        ax = fig.add_subplot(grid[1 + i // cols, i % cols])
        ax.plot(steps, [float(r["true:" + c]) for r in rows], color="k", lw=1, label="true")
        ax.plot(steps, [float(r["received:" + c]) for r in rows], ".", color="tab:red", ms=2, label="received")
        ax.plot(steps, [float(r["used:" + c]) for r in rows], color="tab:blue", lw=0.8, alpha=0.8, label="used")
        ax.set_title(c, fontsize=9)
        ax.tick_params(labelsize=7)
        if i == 0:
            ax.legend(fontsize=7)
    fig.savefig(out, dpi=90)
    print("%s: episode %d, %d steps, %d channels" % (out, episode, len(steps), len(channels)))


if __name__ == "__main__":
    main()
