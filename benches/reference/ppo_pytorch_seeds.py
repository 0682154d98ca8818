# How PPO-clip on CartPole-v1 spreads over seeds in PyTorch: a PPO written for this project from
# the algorithm's equations, shaped like Spinning Up's PyTorch PPO ((64, 64) tanh networks, Adam,
# GAE-lambda buffer, 80 policy steps with early stopping at 1.5 x target_kl, 80 value steps,
# 20 epochs x 4000 steps, one thread). A study script for the README, not part of the tutor.
#
# Run (needs torch, scipy and gymnasium):
#   python benches/reference/ppo_pytorch_seeds.py boot 0 1 2 ...    # V(s_T) bootstrapped at truncation
#   python benches/reference/ppo_pytorch_seeds.py noboot 0 1 2 ...  # truncation treated as the end
import sys
import numpy as np
import scipy.signal
import torch, torch.nn as nn
from torch.distributions import Categorical
import gymnasium as gym

torch.set_num_threads(1)

def mlp(sizes, act=nn.Tanh):
    layers = []
    for j in range(len(sizes) - 1):
        layers += [nn.Linear(sizes[j], sizes[j + 1]), act() if j < len(sizes) - 2 else nn.Identity()]
    return nn.Sequential(*layers)

def cumsum(x, d):
    return scipy.signal.lfilter([1], [1, float(-d)], x[::-1], axis=0)[::-1]

def run(seed, bootstrap_trunc, epochs=20, spe=4000, gamma=0.99, lam=0.97, clip=0.2, pi_lr=3e-4, vf_lr=1e-3, iters=80, target_kl=0.01):
    torch.manual_seed(seed); np.random.seed(seed)
    env = gym.make("CartPole-v1")
    od, na = 4, 2
    pi, v = mlp([od, 64, 64, na]), mlp([od, 64, 64, 1])
    pio, vo = torch.optim.Adam(pi.parameters(), lr=pi_lr), torch.optim.Adam(v.parameters(), lr=vf_lr)
    o, _ = env.reset(seed=seed)
    ep_ret, ep_len = 0, 0
    hist = []
    for ep in range(epochs):
        O = np.zeros((spe, od), np.float32); A = np.zeros(spe, np.int64); R = np.zeros(spe, np.float32)
        V = np.zeros(spe, np.float32); L = np.zeros(spe, np.float32); ADV = np.zeros(spe, np.float32); RET = np.zeros(spe, np.float32)
        start = 0; rets = []
        for t in range(spe):
            with torch.no_grad():
                ot = torch.as_tensor(o, dtype=torch.float32)
                d = Categorical(logits=pi(ot)); a = d.sample(); lp = d.log_prob(a); val = v(ot).squeeze(-1)
            o2, r, term, trunc, _ = env.step(a.item())
            ep_ret += r; ep_len += 1
            O[t], A[t], R[t], V[t], L[t] = o, a.item(), r, val.item(), lp.item()
            o = o2
            timeout = ep_len == 1000
            terminal = term or trunc or timeout
            ended = t == spe - 1
            if terminal or ended:
                boot = (timeout or ended or (trunc and bootstrap_trunc)) and not term
                last = v(torch.as_tensor(o, dtype=torch.float32)).item() if boot else 0.0
                sl = slice(start, t + 1)
                rr = np.append(R[sl], last); vv = np.append(V[sl], last)
                deltas = rr[:-1] + gamma * vv[1:] - vv[:-1]
                ADV[sl] = cumsum(deltas, gamma * lam); RET[sl] = cumsum(rr, gamma)[:-1]
                start = t + 1
                if terminal: rets.append(ep_ret)
                o, _ = env.reset(); ep_ret, ep_len = 0, 0
        adv = (ADV - ADV.mean()) / ADV.std()
        Ot, At, Adv, Ret, Lo = map(torch.as_tensor, (O, A, adv, RET, L))
        for i in range(iters):
            pio.zero_grad()
            logp = Categorical(logits=pi(Ot)).log_prob(At)
            ratio = torch.exp(logp - Lo)
            loss = -(torch.min(ratio * Adv, torch.clamp(ratio, 1 - clip, 1 + clip) * Adv)).mean()
            kl = (Lo - logp).mean().item()
            if kl > 1.5 * target_kl: break
            loss.backward(); pio.step()
        for i in range(iters):
            vo.zero_grad(); lv = ((v(Ot).squeeze(-1) - Ret) ** 2).mean(); lv.backward(); vo.step()
        hist.append(np.mean(rets))
    return hist

if __name__ == "__main__":
    boot = sys.argv[1] == "boot"
    for s in map(int, sys.argv[2:]):
        h = run(s, boot)
        print(f"{'boot' if boot else 'noboot'} seed {s}: last5 {np.mean(h[-5:]):.1f}", flush=True)
