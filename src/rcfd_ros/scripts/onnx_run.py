#!/usr/bin/env python3
"""Runs an ONNX policy (what `rcfd export --onnx` writes) on a batch of states, without rcfd's
engine: the model is read and checked by the onnx package (onnx.checker, full check with shape
inference), then evaluated node by node with numpy in float32. Evaluates the operators of plain
feed-forward graphs: Sub, Add, Mul, Div, MatMul, Gemm, Relu, Tanh, Sigmoid, Clip, Identity;
anything else is refused by name.

usage: onnx_run.py MODEL.onnx STATES.csv [--out ACTIONS.csv] [--compare ACTIONS.csv [--tol 1e-5]]
STATES.csv: one state per row, comma-separated, no header (ACTIONS.csv likewise). Prints a JSON
line last: states, the actions' shape, with --compare the largest absolute difference; exits 1
when it exceeds --tol, 2 on a bad model or input.
Needs Debian's python3-onnx and python3-numpy."""
import argparse
import json
import sys

import numpy as np
import onnx
from onnx import numpy_helper


def attr(node, name, default):
    for a in node.attribute:
        if a.name == name:
            return onnx.helper.get_attribute_value(a)
    return default


def gemm(node, a, b, c=None):
    if attr(node, "transA", 0):
        a = a.T
    if attr(node, "transB", 0):
        b = b.T
    y = np.float32(attr(node, "alpha", 1.0)) * (a @ b)
    if c is not None:
        y = y + np.float32(attr(node, "beta", 1.0)) * c
    return y


def clip(node, x, lo=None, hi=None):
    if lo is not None and lo.size:
        x = np.maximum(x, lo)
    if hi is not None and hi.size:
        x = np.minimum(x, hi)
    return x


OPS = {
    "Sub": lambda n, a, b: a - b,
    "Add": lambda n, a, b: a + b,
    "Mul": lambda n, a, b: a * b,
    "Div": lambda n, a, b: a / b,
    "MatMul": lambda n, a, b: a @ b,
    "Gemm": gemm,
    "Relu": lambda n, x: np.maximum(x, np.float32(0)),
    "Tanh": lambda n, x: np.tanh(x),
    "Sigmoid": lambda n, x: np.float32(1) / (np.float32(1) + np.exp(-x)),
    "Clip": clip,
    "Identity": lambda n, x: x,
}


def run(model, states):
    g = model.graph
    values = {t.name: numpy_helper.to_array(t).astype(np.float32) for t in g.initializer}
    inputs = [i.name for i in g.input if i.name not in values]
    if len(inputs) != 1:
        raise ValueError(f"the graph has {len(inputs)} inputs besides its initializers, expected one")
    values[inputs[0]] = states.astype(np.float32)
    for node in g.node:  # ONNX requires topological order
        if node.domain not in ("", "ai.onnx"):
            raise ValueError(f"node {node.name}: operator domain '{node.domain}' is not evaluated here")
        if node.op_type not in OPS:
            raise ValueError(f"node {node.name}: operator {node.op_type} is not evaluated here")
        args = [values[i] if i else None for i in node.input]
        out = OPS[node.op_type](node, *args)
        values[node.output[0]] = np.asarray(out, dtype=np.float32)
    return values[g.output[0].name]


def read_csv(path, what):
    try:
        a = np.loadtxt(path, delimiter=",", dtype=np.float64, ndmin=2)
    except (OSError, ValueError) as e:
        raise ValueError(f"{what} {path}: {e}")
    if a.size == 0:
        raise ValueError(f"{what} {path}: no rows")
    return a


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("model")
    ap.add_argument("states")
    ap.add_argument("--out")
    ap.add_argument("--compare")
    ap.add_argument("--tol", type=float, default=1e-5)
    a = ap.parse_args()
    try:
        model = onnx.load(a.model)
        onnx.checker.check_model(model, full_check=True)
        states = read_csv(a.states, "states")
        width = model.graph.input[0].type.tensor_type.shape.dim[1].dim_value
        if states.shape[1] != width:
            raise ValueError(f"states {a.states}: {states.shape[1]} values per row, the model takes {width}")
        actions = run(model, states.astype(np.float32))
    except (ValueError, onnx.checker.ValidationError, onnx.onnx_cpp2py_export.shape_inference.InferenceError) as e:
        print(f"onnx_run: {e}", file=sys.stderr)
        return 2
    if not np.all(np.isfinite(actions)):
        print("onnx_run: the model produced non-finite actions", file=sys.stderr)
        return 1
    summary = {"states": int(states.shape[0]), "actions": list(actions.shape),
               "metadata": {p.key: p.value for p in model.metadata_props}}
    if a.out:
        np.savetxt(a.out, actions, delimiter=",", fmt="%.9g")
    rc = 0
    if a.compare:
        try:
            ref = read_csv(a.compare, "actions")
        except ValueError as e:
            print(f"onnx_run: {e}", file=sys.stderr)
            return 2
        if ref.shape != actions.shape:
            print(f"onnx_run: actions {a.compare} are {ref.shape}, the model gave {actions.shape}", file=sys.stderr)
            return 2
        diff = float(np.max(np.abs(ref - actions.astype(np.float64))))
        summary["max_abs_diff"] = diff
        summary["tol"] = a.tol
        if not diff <= a.tol:
            print(f"onnx_run: largest difference {diff:.3g} is above {a.tol:g}", file=sys.stderr)
            rc = 1
    print(json.dumps(summary))
    return rc


if __name__ == "__main__":
    sys.exit(main())
