#!/usr/bin/env python3
"""PyTorch reference for `rcfd bench engine`: the same IQL update step (CORL's IQL with a
deterministic actor) and the same single-sample policy inference, timed on the CPU, the step in
float32 and under CPU autocast to bfloat16 (the counterpart of `rcfd train --matmul bf16`).

Uses Debian's python3-torch (install with `RCFD_BENCH_DEPS=1 bash scripts/deps.sh`, which also
installs OpenBLAS so torch does not run on the reference BLAS). Prints a human summary, and with
--json a last line {"torch_iql_step_ms": ..., "torch_policy_infer_us": ..., ...}."""
import argparse
import json
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


def mlp(sizes, out_act=None):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if out_act is not None:
        layers.append(out_act)
    return nn.Sequential(*layers)


class Iql:
    def __init__(self, obs, act, hidden, lr=3e-4, steps=1_000_000):
        self.q1, self.q2 = mlp([obs + act, hidden, hidden, 1]), mlp([obs + act, hidden, hidden, 1])
        self.q1_t, self.q2_t = mlp([obs + act, hidden, hidden, 1]), mlp([obs + act, hidden, hidden, 1])
        self.q1_t.load_state_dict(self.q1.state_dict())
        self.q2_t.load_state_dict(self.q2.state_dict())
        self.v = mlp([obs, hidden, hidden, 1])
        self.pi = mlp([obs, hidden, hidden, act], nn.Tanh())
        self.q_opt = torch.optim.Adam(list(self.q1.parameters()) + list(self.q2.parameters()), lr=lr)
        self.v_opt = torch.optim.Adam(self.v.parameters(), lr=lr)
        self.pi_opt = torch.optim.Adam(self.pi.parameters(), lr=lr)
        self.pi_sched = torch.optim.lr_scheduler.CosineAnnealingLR(self.pi_opt, steps)

    def update(self, s, a, r, s2, d, gamma=0.99, tau=0.005, expectile=0.7, beta=3.0):
        with torch.no_grad():
            sa = torch.cat([s, a], 1)
            q_t = torch.min(self.q1_t(sa), self.q2_t(sa))
            next_v = self.v(s2)
        # value
        adv = q_t - self.v(s)
        w = torch.abs(expectile - (adv < 0).float())
        v_loss = torch.mean(w * adv ** 2)
        self.v_opt.zero_grad(set_to_none=True)
        v_loss.backward()
        self.v_opt.step()
        # critics
        y = r + gamma * (1.0 - d) * next_v
        q_loss = (F.mse_loss(self.q1(sa), y) + F.mse_loss(self.q2(sa), y)) / 2
        self.q_opt.zero_grad(set_to_none=True)
        q_loss.backward()
        self.q_opt.step()
        with torch.no_grad():
            for p, pt in zip(list(self.q1.parameters()) + list(self.q2.parameters()),
                             list(self.q1_t.parameters()) + list(self.q2_t.parameters())):
                pt.mul_(1 - tau).add_(p, alpha=tau)
        # actor
        exp_adv = torch.exp(beta * adv.detach()).clamp(max=100.0)
        bc = torch.sum((self.pi(s) - a) ** 2, dim=1, keepdim=True)
        pi_loss = torch.mean(exp_adv * bc)
        self.pi_opt.zero_grad(set_to_none=True)
        pi_loss.backward()
        self.pi_opt.step()
        self.pi_sched.step()


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--obs", type=int, default=11)
    ap.add_argument("--act", type=int, default=3)
    ap.add_argument("--hidden", type=int, default=256)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--blocks", type=int, default=5, help="step time = median over this many blocks of steps")
    ap.add_argument("--infer-reps", type=int, default=20000)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--no-bf16", action="store_true", help="skip the step under CPU autocast to bfloat16")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    torch.manual_seed(0)
    B = a.batch
    s, s2 = torch.randn(B, a.obs), torch.randn(B, a.obs)
    act = torch.rand(B, a.act) * 2 - 1
    r = torch.randn(B, 1)
    d = (torch.rand(B, 1) < 0.01).float()
    def time_steps(th, bf16):
        torch.set_num_threads(th)
        agent = Iql(a.obs, a.act, a.hidden)
        # autocast runs the products in bfloat16 (oneDNN, AMX where the CPU has it), as rcfd's
        # --matmul bf16; its weight cache must be off, or casts made under no_grad lose their grad
        ctx = lambda: torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16, cache_enabled=False)
        for _ in range(a.warmup):
            with ctx():
                agent.update(s, act, r, s2, d)
        # the median over blocks of steps, as rcfd bench engine times its own step
        block_ms = []
        blocks = max(1, min(a.blocks, a.steps))
        for k in range(blocks):
            n = a.steps // blocks + (1 if k < a.steps % blocks else 0)
            t0 = time.perf_counter()
            for _ in range(n):
                with ctx():
                    agent.update(s, act, r, s2, d)
            block_ms.append((time.perf_counter() - t0) * 1e3 / n)
        return statistics.median(block_ms)

    threads = [int(x) for x in a.threads.split(",")]
    by_threads = {th: time_steps(th, False) for th in threads}
    bf16_by_threads = {} if a.no_bf16 else {th: time_steps(th, True) for th in threads}
    settings = [(ms, th, "fp32") for th, ms in by_threads.items()] + [(ms, th, "bf16") for th, ms in bf16_by_threads.items()]
    best_ms, best_th, best_prec = min(settings)
    torch.set_num_threads(1)
    pi = mlp([a.obs, a.hidden, a.hidden, a.act], nn.Tanh())
    x = torch.randn(1, a.obs)
    with torch.no_grad():
        for _ in range(200):
            pi(x)
        t0 = time.perf_counter()
        for _ in range(a.infer_reps):
            pi(x)
        infer_us = (time.perf_counter() - t0) * 1e6 / a.infer_reps
    for th, ms in sorted(by_threads.items()):
        print(f"torch IQL step, fp32, {th} thread(s): {ms:.2f} ms")
    for th, ms in sorted(bf16_by_threads.items()):
        print(f"torch IQL step, autocast bf16, {th} thread(s): {ms:.2f} ms")
    print(f"torch policy inference (1 thread, no_grad): {infer_us:.1f} us")
    if a.json:
        print(json.dumps({"torch_iql_step_ms": best_ms, "torch_best_threads": best_th, "torch_best_precision": best_prec,
                          "torch_iql_step_ms_by_threads": {str(k): v for k, v in by_threads.items()},
                          "torch_iql_step_ms_bf16_by_threads": {str(k): v for k, v in bf16_by_threads.items()},
                          "torch_policy_infer_us": infer_us, "torch_version": torch.__version__}))


if __name__ == "__main__":
    main()
