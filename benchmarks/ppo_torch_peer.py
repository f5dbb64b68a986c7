#!/usr/bin/python3
"""The PyTorch peer of benchmarks/ppo_bench.cpp: the same PPO minibatch update and the same
single-observation inference, on ONE thread (torch.set_num_threads(1)), so the two can be read
side by side.

Update (batch 4096): actor obs -> 32 -> 32 -> act (ReLU, then ELU as the tasks' configs have it) and
critic obs -> 32 -> 32 -> 1 forward,
the loss rl_games' a2c_continuous computes (clipped surrogate, clipped value loss x 0.5 x
critic_coef, entropy, bounds loss), backward, clip_grad_norm_(1.0), Adam step. Inference: the
actor on one observation under no_grad, clamped to [-1, 1] (the observation normalisation
elemental does first is left out here, which favours PyTorch slightly).

Install PyTorch with scripts/install-bench-deps.sh (Debian's python3-torch, 1.13 + OpenBLAS).
Run: /usr/bin/python3 benchmarks/ppo_torch_peer.py [--seconds 2]   (Debian's Python, where python3-torch lives)
"""
import argparse
import math
import os
import time

# One thread everywhere: PyTorch's intra-op pool and the BLAS underneath it (OpenBLAS otherwise
# starts a thread per core and spins them against each other).
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import torch  # noqa: E402
import torch.nn as nn


def mlp(inp, hidden, out, act=nn.ReLU):
    layers, d = [], inp
    for h in hidden:
        layers += [nn.Linear(d, h), act()]
        d = h
    layers.append(nn.Linear(d, out))
    return nn.Sequential(*layers)


class Policy(nn.Module):
    def __init__(self, obs, act, hidden=(32, 32), activation=nn.ReLU):
        super().__init__()
        self.actor = mlp(obs, hidden, act, activation)
        self.critic = mlp(obs, hidden, 1, activation)
        self.log_std = nn.Parameter(torch.zeros(act))


def update(model, opt, b, e_clip=0.2, critic_coef=4.0, entropy_coef=0.0, bounds_coef=1e-4):
    mu = model.actor(b["obs"])
    v = model.critic(b["obs"]).squeeze(1)
    sigma = model.log_std.exp()
    dist = torch.distributions.Normal(mu, sigma)
    nlp = -dist.log_prob(b["actions"]).sum(1)
    ratio = torch.exp(b["old_nlp"] - nlp)
    adv = b["adv"]
    a_loss = torch.max(-adv * ratio, -adv * torch.clamp(ratio, 1 - e_clip, 1 + e_clip)).mean()
    v_clipped = b["old_v"] + (v - b["old_v"]).clamp(-e_clip, e_clip)
    c_loss = torch.max((v - b["ret"]) ** 2, (v_clipped - b["ret"]) ** 2).mean()
    entropy = dist.entropy().sum(1).mean()
    b_loss = ((mu - 1.1).clamp_min(0) ** 2 + (mu + 1.1).clamp_max(0) ** 2).sum(1).mean()
    loss = a_loss + 0.5 * critic_coef * c_loss - entropy_coef * entropy + bounds_coef * b_loss
    with torch.no_grad():  # rl_games' policy_kl, for the adaptive learning rate
        kl = (b["old_log_std"] - model.log_std + (sigma ** 2 + (b["old_mu"] - mu) ** 2) /
              (2 * b["old_log_std"].exp() ** 2) - 0.5).sum(1).mean()
    opt.zero_grad(set_to_none=True)
    loss.backward()
    nn.utils.clip_grad_norm_(model.parameters(), 1.0)
    opt.step()
    return kl


def timed(fn, seconds):
    """CPU seconds per call (the process's CPU time, as Google Benchmark's CPU column, so a
    loaded machine inflates neither side), measured for about `seconds` of wall time."""
    fn()  # warm up
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while True:
        fn()
        n += 1
        if time.perf_counter() - t0 >= seconds:
            return (time.process_time() - c0) / n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--batch", type=int, default=4096)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)
    torch.manual_seed(7)
    print(f"PyTorch {torch.__version__}, 1 thread, batch {args.batch}")
    for obs_dim, act_dim, elu in ((60, 8, 0), (60, 8, 1), (4, 1, 0), (4, 1, 1)):
        model = Policy(obs_dim, act_dim, activation=nn.ELU if elu else nn.ReLU)
        opt = torch.optim.Adam(model.parameters(), lr=1e-5, eps=1e-8)
        m = args.batch
        obs = torch.randn(m, obs_dim)
        with torch.no_grad():
            mu = model.actor(obs)
            eps = torch.randn(m, act_dim)
            actions = mu + eps
            old_nlp = 0.5 * (eps ** 2).sum(1) + 0.5 * act_dim * math.log(2 * math.pi)
            ret = torch.randn(m)
        b = dict(obs=obs, actions=actions, old_mu=mu.clone(), old_nlp=old_nlp, adv=torch.randn(m), ret=ret,
                 old_v=ret + 0.1 * torch.randn(m), old_log_std=model.log_std.detach().clone())
        t_update = timed(lambda: update(model, opt, b), args.seconds)
        one = torch.randn(1, obs_dim)

        def infer():
            with torch.no_grad():
                return model.actor(one).clamp(-1, 1)

        t_infer = timed(infer, args.seconds)
        print(f"obs {obs_dim:3d} -> [32, 32] {'ELU ' if elu else 'ReLU'} -> act {act_dim}: update {t_update / m * 1e9:7.1f} ns/sample   "
              f"inference {t_infer * 1e6:6.2f} us/observation")


if __name__ == "__main__":
    main()
