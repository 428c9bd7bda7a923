#!/usr/bin/env python3
"""PyTorch reference for `rcfd bench train` and `rcfd bench engine`: the update step of each of
rcfd's offline algorithms, written the way a careful PyTorch user writes it (after CORL's
single-file implementations: one Adam per network, ensembles as batched products), timed on the
CPU in float32 and under CPU autocast to bfloat16 (the counterpart of `rcfd train --matmul bf16`),
on each thread count; and the machine's float32 matrix product through torch (OpenBLAS on Debian).

Each algorithm does the work of rcfd's update for the same settings (`--settings`, a JSON object
written by `rcfd bench train` from the training config): the same networks, batch, ensemble sizes
and sampled actions. The random batch stands in for a log: the step's cost does not depend on it.

Uses Debian's python3-torch (install with `RCFD_BENCH_DEPS=1 bash scripts/deps.sh`). Prints a human
summary, and with --json a last line {"torch_step_ms": ..., "torch_step_ms_by_threads": ..., ...}."""
import argparse
import json
import math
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


class VectorizedLinear(nn.Module):
    """n linear layers applied at once to an (n, B, in) input (CORL's EDAC)."""

    def __init__(self, fan_in, fan_out, n):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n, fan_in, fan_out))
        self.bias = nn.Parameter(torch.empty(n, 1, fan_out))
        for i in range(n):
            nn.init.kaiming_uniform_(self.weight[i].T, a=math.sqrt(5))
        bound = 1 / math.sqrt(fan_in)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x):
        return x @ self.weight + self.bias


class Ensemble(nn.Module):
    """n critics Q(s, a); forward gives (n, B). Twin critics are two plain MLPs (CORL's IQL and
    CQL; faster in torch than a batched product for two), larger ensembles one batched MLP (CORL's
    EDAC)."""

    def __init__(self, fan_in, hidden, n):
        super().__init__()
        sizes = [fan_in] + hidden + [1]
        self.n = n
        if n <= 2:
            self.nets = nn.ModuleList([mlp(sizes) for _ in range(n)])
            return
        self.nets = None
        layers = []
        for i in range(len(sizes) - 1):
            layers.append(VectorizedLinear(sizes[i], sizes[i + 1], n))
            if i < len(sizes) - 2:
                layers.append(nn.ReLU())
        self.net = nn.Sequential(*layers)

    def forward(self, x):  # x: (B, in) or (n, B, in)
        if self.nets is not None:
            return torch.stack([net(x if x.dim() == 2 else x[i]).squeeze(-1) for i, net in enumerate(self.nets)])
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.n, -1, -1)
        return self.net(x).squeeze(-1)


def polyak(target, source, tau):
    with torch.no_grad():
        for pt, p in zip(target.parameters(), source.parameters()):
            pt.mul_(1 - tau).add_(p, alpha=tau)


def frozen(module):
    """context: the module's parameters get no gradient (a critic seen by an actor's loss)."""

    class Ctx:
        def __enter__(self):
            for p in module.parameters():
                p.requires_grad_(False)

        def __exit__(self, *exc):
            for p in module.parameters():
                p.requires_grad_(True)

    return Ctx()


class TanhGaussian(nn.Module):
    def __init__(self, obs, act, hidden):
        super().__init__()
        self.net = mlp([obs] + hidden + [2 * act])
        self.act = act

    def sample(self, s):
        out = self.net(s)
        mu, log_std = out[..., : self.act], out[..., self.act :].clamp(-20, 2)
        std = log_std.exp()
        u = mu + std * torch.randn_like(mu)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mu) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        logp = logp - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1)
        return a, logp


class Bc:
    def __init__(self, c):
        self.pi = mlp([c["obs"]] + c["hidden"] + [c["act"]], nn.Tanh())
        self.opt = torch.optim.Adam(self.pi.parameters(), lr=c["lr"])

    def update(self, s, a, r, s2, d):
        loss = ((self.pi(s) - a) ** 2).sum(1).mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()


class Iql:
    """IQL (CORL) with a deterministic actor; with num_critics > 2, a quantile of the target
    ensemble, a Huber TD loss and a clipped target it is RIQL's value learning."""

    def __init__(self, c, train_actor=True):
        o, a, h, n = c["obs"], c["act"], c["hidden"], c["num_critics"]
        self.c, self.train_actor = c, train_actor
        self.q, self.q_t = Ensemble(o + a, h, n), Ensemble(o + a, h, n)
        self.q_t.load_state_dict(self.q.state_dict())
        self.v = mlp([o] + h + [1])
        self.q_opt = torch.optim.Adam(self.q.parameters(), lr=c["lr"])
        self.v_opt = torch.optim.Adam(self.v.parameters(), lr=c["lr"])
        if train_actor:
            self.pi = mlp([o] + h + [a], nn.Tanh())
            self.pi_opt = torch.optim.Adam(self.pi.parameters(), lr=c["lr"])
            self.pi_sched = torch.optim.lr_scheduler.CosineAnnealingLR(self.pi_opt, 1_000_000)

    def update(self, s, a, r, s2, d):
        c = self.c
        sa = torch.cat([s, a], 1)
        with torch.no_grad():
            qs = self.q_t(sa)
            q_t = qs.min(0).values if c["quantile"] <= 0 else torch.quantile(qs.float(), c["quantile"], dim=0)
            next_v = self.v(s2).squeeze(-1)
        adv = q_t - self.v(s).squeeze(-1)
        w = torch.abs(c["expectile"] - (adv < 0).float())
        v_loss = torch.mean(w * adv ** 2)
        self.v_opt.zero_grad(set_to_none=True)
        v_loss.backward()
        self.v_opt.step()
        y = r + c["gamma"] * (1.0 - d) * next_v
        if c["clip_target"]:
            y = y.clamp(-100, 1000)
        td = self.q(sa) - y.unsqueeze(0)
        q_loss = F.smooth_l1_loss(td, torch.zeros_like(td), beta=c["huber_sigma"] ** 2) if c["huber_sigma"] > 0 \
            else (td ** 2).mean()
        self.q_opt.zero_grad(set_to_none=True)
        q_loss.backward()
        self.q_opt.step()
        polyak(self.q_t, self.q, c["tau"])
        self.adv = adv.detach()
        if self.train_actor:
            exp_adv = torch.exp(c["beta"] * self.adv).clamp(max=c["max_weight"])
            pi_loss = torch.mean(exp_adv * ((self.pi(s) - a) ** 2).sum(1))
            self.pi_opt.zero_grad(set_to_none=True)
            pi_loss.backward()
            self.pi_opt.step()
            self.pi_sched.step()


def actor_and_temperature_step(agent, s):
    """The soft actor's step (critics frozen) and the entropy temperature's, as CQL and EDAC take
    them; returns the temperature the critics' target uses."""
    alpha = agent.log_alpha.exp().detach()
    a_pi, logp = agent.pi.sample(s)
    with frozen(agent.q):
        q_pi = agent.q(torch.cat([s, a_pi], 1)).min(0).values
    pi_loss = (alpha * logp - q_pi).mean()
    agent.pi_opt.zero_grad(set_to_none=True)
    pi_loss.backward()
    agent.pi_opt.step()
    alpha_loss = -(agent.log_alpha * (logp.detach() + agent.target_entropy)).mean()
    agent.alpha_opt.zero_grad(set_to_none=True)
    alpha_loss.backward()
    agent.alpha_opt.step()
    return alpha


class Cql:
    """CQL (CORL's continuous CQL without the Lagrange variant): two critics, n actions from each of
    U(-1, 1), pi(s) and pi(s') evaluated at s in one pass, automatic entropy temperature."""

    def __init__(self, c):
        o, a, h = c["obs"], c["act"], c["hidden"]
        self.c = c
        self.q, self.q_t = Ensemble(o + a, h, 2), Ensemble(o + a, h, 2)
        self.q_t.load_state_dict(self.q.state_dict())
        self.pi = TanhGaussian(o, a, h)
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.q_opt = torch.optim.Adam(self.q.parameters(), lr=c["critic_lr"])
        self.pi_opt = torch.optim.Adam(self.pi.parameters(), lr=c["actor_lr"])
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=c["alpha_lr"])
        self.target_entropy = -a

    def update(self, s, a, r, s2, d):
        c, B, n, A = self.c, s.shape[0], self.c["n_actions"], a.shape[1]
        alpha = actor_and_temperature_step(self, s)
        # critics: TD and the conservative term
        with torch.no_grad():
            a2, _ = self.pi.sample(s2)
            y = r + c["gamma"] * (1 - d) * self.q_t(torch.cat([s2, a2], 1)).min(0).values
            s_rep, s2_rep = s.repeat(n, 1), s2.repeat(n, 1)
            a_cur, lp_cur = self.pi.sample(s_rep)
            a_nxt, lp_nxt = self.pi.sample(s2_rep)
        q_data = self.q(torch.cat([s, a], 1))
        td_loss = ((q_data - y.unsqueeze(0)) ** 2).mean(1).sum()
        a_rand = torch.rand(n * B, A) * 2 - 1
        all_a = torch.cat([a_rand, a_cur, a_nxt], 0)
        q_all = self.q(torch.cat([s.repeat(3 * n, 1), all_a], 1)).view(2, 3, n, B)
        log_u = A * math.log(0.5)
        corr = torch.stack([torch.full_like(lp_cur, log_u), lp_cur, lp_nxt]).view(1, 3, n, B)
        vals = (q_all - corr).reshape(2, 3 * n, B) / c["temperature"]
        lse = torch.logsumexp(vals, dim=1) * c["temperature"]
        cql_loss = c["cql_alpha"] * (lse - q_data).mean(1).sum()
        self.q_opt.zero_grad(set_to_none=True)
        (td_loss + cql_loss).backward()
        self.q_opt.step()
        polyak(self.q_t, self.q, c["tau"])


class Edac:
    """EDAC (CORL): N critics as one batched MLP, the diversity term from the critics' action
    gradients (autograd with create_graph), automatic entropy temperature."""

    def __init__(self, c):
        o, a, h, n = c["obs"], c["act"], c["hidden"], c["num_critics"]
        self.c = c
        self.q, self.q_t = Ensemble(o + a, h, n), Ensemble(o + a, h, n)
        self.q_t.load_state_dict(self.q.state_dict())
        self.pi = TanhGaussian(o, a, h)
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.q_opt = torch.optim.Adam(self.q.parameters(), lr=c["lr"])
        self.pi_opt = torch.optim.Adam(self.pi.parameters(), lr=c["lr"])
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=c["lr"])
        self.target_entropy = -a

    def update(self, s, a, r, s2, d):
        c, N, B = self.c, self.c["num_critics"], s.shape[0]
        alpha = actor_and_temperature_step(self, s)
        with torch.no_grad():
            a2, lp2 = self.pi.sample(s2)
            y = r + c["gamma"] * (1 - d) * (self.q_t(torch.cat([s2, a2], 1)).min(0).values - alpha * lp2)
        s_tile = s.unsqueeze(0).expand(N, -1, -1)
        a_tile = a.unsqueeze(0).expand(N, -1, -1).clone().requires_grad_(True)
        q = self.q(torch.cat([s_tile, a_tile], 2))
        q_loss = ((q - y.unsqueeze(0)) ** 2).mean(1).sum()
        g = torch.autograd.grad(q.sum(), a_tile, retain_graph=True, create_graph=True)[0]
        g = g / (g.norm(dim=2, keepdim=True) + 1e-10)
        g = g.transpose(0, 1)  # B x N x A
        sim = g @ g.transpose(1, 2)
        div = ((1 - torch.eye(N)).unsqueeze(0) * sim).sum((1, 2)).mean() / (N - 1)
        self.q_opt.zero_grad(set_to_none=True)
        (q_loss + c["eta"] * div).backward()
        self.q_opt.step()
        polyak(self.q_t, self.q, c["tau"])


class Rcfd:
    """RCFD's policy stage: IQL's value learning, then one joint step of the CausalVAE (ELBO, SCM
    layer c = (I - A^T)^-1 eps, the DAG penalty), the counterfactual losses (cosine L_cause,
    InfoNCE against the batch) and advantage-weighted BC of a policy on the causal features."""

    def __init__(self, c):
        o, a, m = c["obs"], c["act"], c["latent"]
        self.c, self.m = c, m
        self.iql = Iql(c, train_actor=False)
        self.enc = mlp([o] + c["encoder_hidden"] + [4 * m])
        self.dec = mlp([2 * m] + c["decoder_hidden"] + [o])
        self.A = nn.Parameter(torch.zeros(m, m))
        self.pi = mlp([m] + c["actor_hidden"] + [a], nn.Tanh())
        params = list(self.enc.parameters()) + list(self.dec.parameters()) + [self.A] + list(self.pi.parameters())
        self.opt = torch.optim.Adam(params, lr=c["rep_lr"])
        self.offdiag = 1 - torch.eye(m)

    def encode(self, s):
        e = self.enc(s)
        m = self.m
        mu_eps, lv_eps = e[:, :m], e[:, m : 2 * m].clamp(-10, 4)
        mu_n, lv_n = e[:, 2 * m : 3 * m], e[:, 3 * m :].clamp(-10, 4)
        return mu_eps, lv_eps, mu_n, lv_n

    def scm(self, eps):  # c = (I - A^T)^-1 eps, rows are samples
        M = torch.eye(self.m) - (self.A * self.offdiag).T
        return torch.linalg.solve(M, eps.T).T

    def update(self, s, a, r, s2, d):
        c, m, B = self.c, self.m, s.shape[0]
        self.iql.update(s, a, r, s2, d)
        mu_eps, lv_eps, mu_n, lv_n = self.encode(s)
        eps = mu_eps + (0.5 * lv_eps).exp() * torch.randn_like(mu_eps)
        n = mu_n + (0.5 * lv_n).exp() * torch.randn_like(mu_n)
        cz = self.scm(eps)
        recon = 0.5 * ((self.dec(torch.cat([cz, n], 1)) - s) ** 2).sum(1).mean()
        kl = 0.5 * ((mu_eps ** 2 + lv_eps.exp() - lv_eps - 1).sum(1).mean() +
                    (mu_n ** 2 + lv_n.exp() - lv_n - 1).sum(1).mean())
        Am = self.A * self.offdiag
        h = torch.trace(torch.linalg.matrix_power(torch.eye(m) + Am * Am / m, m)) - m
        total = c["lambda_vae"] * (recon + c["kl_weight"] * kl + 3 * h + 0.5 * h * h)
        phi = self.scm(mu_eps)
        P = round(c["intervention_prob"] * B)
        if P >= 2:
            n_t = n[:P] + c["intervention_noise"] * torch.randn(P, m)
            phi_t = self.scm(self.encode(self.dec(torch.cat([cz[:P], n_t], 1)))[0])
            phi_s = phi[:P]
            cause = (1 - F.cosine_similarity(phi_s, phi_t, dim=1)).mean()
            za, zp, zn = F.normalize(phi_s, dim=1), F.normalize(phi_t, dim=1), F.normalize(phi, dim=1)
            neg = za @ zn.T
            neg = neg - 1e9 * torch.eye(P, B)  # the anchor itself is no negative
            logits = torch.cat([(za * zp).sum(1, keepdim=True), neg], 1) / c["temperature"]
            nce = -F.log_softmax(logits, dim=1)[:, 0].mean()
            total = total + c["lambda_cause"] * cause + c["lambda_contrastive"] * nce
        w = torch.exp(c["beta"] * self.iql.adv).clamp(max=c["max_weight"])
        total = total + (w * ((self.pi(phi) - a) ** 2).sum(1)).mean()
        self.opt.zero_grad(set_to_none=True)
        total.backward()
        self.opt.step()


class DtBlock(nn.Module):
    """CORL's DT block: pre-LN, torch's multi-head attention under a causal mask, a 4x GELU MLP."""

    def __init__(self, d, heads, p):
        super().__init__()
        self.ln1, self.ln2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.att = nn.MultiheadAttention(d, heads, dropout=0.0, batch_first=True)
        self.drop = nn.Dropout(p)
        self.mlp = nn.Sequential(nn.Linear(d, 4 * d), nn.GELU(), nn.Linear(4 * d, d), nn.Dropout(p))

    def forward(self, x, mask):
        h = self.ln1(x)
        x = x + self.drop(self.att(h, h, h, attn_mask=mask, need_weights=False)[0])
        return x + self.mlp(self.ln2(x))


class Dt:
    """Decision Transformer (CORL's dt.py) with RDT's additions where the settings ask for them:
    a reward head on the action tokens, Gaussian-weighted losses, prediction dropout. AdamW with
    the warm-up, gradient-norm clip. Trains on a fixed random batch of windows (the cost of a step
    does not depend on the data); the correction's bookkeeping is not timed (it is a few
    elementwise passes over the predictions)."""

    def __init__(self, c):
        self.c = c
        o, a, d, K = c["obs"], c["act"], c["embed"], c["context"]
        self.K = K
        self.state_emb, self.action_emb, self.return_emb = nn.Linear(o, d), nn.Linear(a, d), nn.Linear(1, d)
        self.timestep_emb = nn.Embedding(c["max_steps"] + K, d)
        self.emb_norm, self.out_norm = nn.LayerNorm(d), nn.LayerNorm(d)
        self.emb_drop, self.pred_drop = nn.Dropout(c["embedding_dropout"]), nn.Dropout(c["prediction_dropout"])
        self.blocks = nn.ModuleList([DtBlock(d, c["heads"], c["residual_dropout"]) for _ in range(c["layers"])])
        self.action_head = nn.Sequential(nn.Linear(d, a), nn.Tanh())
        mods = [self.state_emb, self.action_emb, self.return_emb, self.timestep_emb, self.emb_norm, self.out_norm,
                self.blocks, self.action_head]
        self.reward_head = None
        if c["reward_head"]:
            self.reward_head = nn.Sequential(nn.Linear(d, d), nn.GELU(), nn.Linear(d, 1))
            mods.append(self.reward_head)
        self.params = [p for m in mods for p in m.parameters()]
        self.opt = torch.optim.AdamW(self.params, lr=c["lr"], weight_decay=c["weight_decay"])
        B = c["batch"]
        self.mask = torch.triu(torch.ones(3 * K, 3 * K, dtype=torch.bool), 1)
        self.s, self.a = torch.randn(B, K, o), torch.rand(B, K, a) * 2 - 1
        self.g, self.r = torch.rand(B, K, 1), torch.rand(B, K, 1) * 0.004
        self.t = torch.randint(0, c["max_steps"], (B, 1)) + torch.arange(K)
        self.valid = torch.ones(B, K, 1)

    def update(self, *unused):
        c, B, K = self.c, self.s.shape[0], self.K
        pos = self.timestep_emb(self.t)
        tokens = torch.stack([self.return_emb(self.g) + pos, self.state_emb(self.s) + pos,
                              self.action_emb(self.a) + pos], dim=2).reshape(B, 3 * K, -1)
        x = self.emb_drop(self.emb_norm(tokens))
        for blk in self.blocks:
            x = blk(x, self.mask)
        x = self.pred_drop(self.out_norm(x))
        err = (self.action_head(x[:, 1::3]) - self.a) ** 2
        w = torch.exp(-c["action_weight_coef"] * err.mean(-1, keepdim=True)).detach() * self.valid
        loss = (err * w).mean()
        if self.reward_head is not None and c["reward_loss"] > 0:
            rerr = (self.reward_head(x[:, 2::3]) - self.r) ** 2
            wr = torch.exp(-c["reward_weight_coef"] * rerr.mean(-1, keepdim=True)).detach() * self.valid
            loss = loss + c["reward_loss"] * (rerr * wr).mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.params, c["clip_grad"])
        self.opt.step()


ALGOS = {"bc": Bc, "iql": Iql, "riql": Iql, "cql": Cql, "edac": Edac, "rcfd": Rcfd, "dt": Dt, "rdt": Dt}

DEFAULTS = {"obs": 11, "act": 3, "batch": 256, "hidden": [256, 256], "lr": 3e-4, "gamma": 0.99, "tau": 0.005,
            "num_critics": 2, "expectile": 0.7, "beta": 3.0, "max_weight": 100.0, "quantile": 0.0,
            "huber_sigma": 0.0, "clip_target": False}


def median_block_ms(step, steps, blocks):
    blocks = max(1, min(blocks, steps))
    out = []
    for k in range(blocks):
        n = steps // blocks + (1 if k < steps % blocks else 0)
        t0 = time.perf_counter()
        for _ in range(n):
            step()
        out.append((time.perf_counter() - t0) * 1e3 / n)
    return statistics.median(out)


def sgemm_gflops(th, n=256, reps=20):
    torch.set_num_threads(th)
    a, b = torch.randn(n, n), torch.randn(n, n)
    best = 1e300
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            torch.mm(a, b)
        best = min(best, (time.perf_counter() - t0) / reps)
    return 2 * n ** 3 / best / 1e9


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", default="iql", choices=sorted(ALGOS))
    ap.add_argument("--settings", default="{}", help="JSON object of the algorithm's settings (rcfd bench train)")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--blocks", type=int, default=5, help="step time = median over this many blocks of steps")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--no-bf16", action="store_true", help="skip the step under CPU autocast to bfloat16")
    ap.add_argument("--infer-reps", type=int, default=0,
                    help="also time single-sample inference of the obs-hidden-act policy this many times")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    c = dict(DEFAULTS)
    c.update(json.loads(a.settings))
    torch.manual_seed(0)
    B = c["batch"]
    s, s2 = torch.randn(B, c["obs"]), torch.randn(B, c["obs"])
    act = torch.rand(B, c["act"]) * 2 - 1
    r = torch.randn(B)
    d = (torch.rand(B) < 0.01).float()

    def time_steps(th, bf16):
        torch.set_num_threads(th)
        torch.manual_seed(1)
        agent = ALGOS[a.algo](c)
        # autocast runs the products in bfloat16 (oneDNN), as rcfd's --matmul bf16; its weight
        # cache must be off, or casts made under no_grad lose their grad
        ctx = lambda: torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16, cache_enabled=False)

        def step():
            with ctx():
                agent.update(s, act, r, s2, d)

        for _ in range(a.warmup):
            step()
        return median_block_ms(step, a.steps, a.blocks)

    threads = [int(x) for x in a.threads.split(",")]
    by_threads = {th: time_steps(th, False) for th in threads}
    bf16_by_threads = {} if a.no_bf16 else {th: time_steps(th, True) for th in threads}
    settings = [(ms, th, "fp32") for th, ms in by_threads.items()] + \
               [(ms, th, "bf16") for th, ms in bf16_by_threads.items()]
    best_ms, best_th, best_prec = min(settings)
    mm = {th: sgemm_gflops(th) for th in threads}
    for th, ms in sorted(by_threads.items()):
        print(f"torch {a.algo} step, fp32, {th} thread(s): {ms:.2f} ms")
    for th, ms in sorted(bf16_by_threads.items()):
        print(f"torch {a.algo} step, autocast bf16, {th} thread(s): {ms:.2f} ms")
    for th, g in sorted(mm.items()):
        print(f"torch float32 256^3 mm, {th} thread(s): {g:.1f} GFLOP/s")
    out = {"torch_algo": a.algo, "torch_step_ms": best_ms, "torch_best_threads": best_th,
           "torch_best_precision": best_prec, "torch_step_ms_fp32": min(by_threads.values()),
           "torch_step_ms_by_threads": {str(k): v for k, v in by_threads.items()},
           "torch_step_ms_bf16_by_threads": {str(k): v for k, v in bf16_by_threads.items()},
           "torch_sgemm_gflops": {str(k): v for k, v in mm.items()},
           "torch_version": torch.__version__, "torch_blas": torch.__config__.show().count("OpenBLAS") > 0}
    if a.infer_reps > 0:
        torch.set_num_threads(1)
        pi = mlp([c["obs"]] + c["hidden"] + [c["act"]], nn.Tanh())
        x = torch.randn(1, c["obs"])
        with torch.no_grad():
            for _ in range(200):
                pi(x)
            t0 = time.perf_counter()
            for _ in range(a.infer_reps):
                pi(x)
            infer_us = (time.perf_counter() - t0) * 1e6 / a.infer_reps
        print(f"torch policy inference (1 thread, no_grad): {infer_us:.1f} us")
        out["torch_policy_infer_us"] = infer_us
    if a.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
