#!/usr/bin/env python3
"""t-SNE of RCFD's causal and non-causal features (the export of `rcfd analyze --tsne-out`).

usage: plot_tsne.py features.csv out.png
Needs Debian's python3-sklearn and python3-matplotlib."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from sklearn.manifold import TSNE  # noqa: E402


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    kinds, rows = [], []
    with open(sys.argv[1], newline="") as f:
        for r in csv.DictReader(f):
            kinds.append(r["kind"])
            rows.append([float(v) for k, v in r.items() if k.startswith("f")])
    if not rows:
        sys.exit(f"{sys.argv[1]}: no feature rows")
    x = np.array(rows)
    x = (x - x.mean(0)) / (x.std(0) + 1e-9)
    y = TSNE(n_components=2, perplexity=30, init="pca", random_state=0).fit_transform(x)
    kinds = np.array(kinds)
    fig, ax = plt.subplots(figsize=(5, 5))
    for kind, colour in (("causal", "tab:blue"), ("non_causal", "tab:red")):
        m = kinds == kind
        ax.scatter(y[m, 0], y[m, 1], s=6, c=colour, label=kind.replace("_", "-"), alpha=0.7)
    ax.legend()
    ax.set_title("t-SNE of RCFD features")
    fig.tight_layout()
    fig.savefig(sys.argv[2] + ".tmp.png", dpi=120)
    import os

    os.replace(sys.argv[2] + ".tmp.png", sys.argv[2])
    print(f"wrote {sys.argv[2]}")


if __name__ == "__main__":
    main()
