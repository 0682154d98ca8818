# The PyTorch side of the TD3 speed ratio, measured in the same session as the Rust bench.
#
# A TD3 written for this project from the algorithm's equations, shaped the way Spinning Up's
# PyTorch TD3 is (nn.Sequential MLPs of (256, 256) ReLU, one Adam per network group, Q
# parameters frozen with requires_grad during the policy step, polyak update with in-place
# mul_/add_, numpy replay buffer, one thread) and with the same settings as
# `cargo bench --bench td3_pendulum`: Pendulum-v1, 5 epochs x 4000 steps, seed 0, Spinning Up's
# defaults. It is a timing reference only, not part of the tutor.
#
# Run (needs torch and gymnasium in a Python environment):
#   python benches/reference/td3_pytorch.py
import copy
import time
import numpy as np
import torch
import torch.nn as nn
import gymnasium as gym

torch.set_num_threads(1)


def mlp(sizes, act, out_act=nn.Identity):
    layers = []
    for j in range(len(sizes) - 1):
        layers += [nn.Linear(sizes[j], sizes[j + 1]), act() if j < len(sizes) - 2 else out_act()]
    return nn.Sequential(*layers)


class Actor(nn.Module):
    def __init__(self, od, ad, lim):
        super().__init__()
        self.net = mlp([od, 256, 256, ad], nn.ReLU, nn.Tanh)
        self.lim = lim

    def forward(self, o):
        return self.lim * self.net(o)


class Q(nn.Module):
    def __init__(self, od, ad):
        super().__init__()
        self.net = mlp([od + ad, 256, 256, 1], nn.ReLU)

    def forward(self, o, a):
        return torch.squeeze(self.net(torch.cat([o, a], dim=-1)), -1)


class AC(nn.Module):
    def __init__(self, od, ad, lim):
        super().__init__()
        self.pi, self.q1, self.q2 = Actor(od, ad, lim), Q(od, ad), Q(od, ad)

    def act(self, o):
        with torch.no_grad():
            return self.pi(o).numpy()


def main():
    seed, epochs, spe = 0, 5, 4000
    gamma, polyak, lr, batch = 0.99, 0.995, 1e-3, 100
    start_steps, update_after, update_every = 10000, 1000, 50
    act_noise, target_noise, noise_clip, policy_delay = 0.1, 0.2, 0.5, 2
    torch.manual_seed(seed)
    np.random.seed(seed)
    env, test_env = gym.make("Pendulum-v1"), gym.make("Pendulum-v1")
    od, ad = env.observation_space.shape[0], env.action_space.shape[0]
    lim = float(env.action_space.high[0])
    ac = AC(od, ad, lim)
    targ = copy.deepcopy(ac)
    for p in targ.parameters():
        p.requires_grad = False
    q_params = list(ac.q1.parameters()) + list(ac.q2.parameters())
    size = int(1e6)
    O = np.zeros((size, od), np.float32); O2 = np.zeros((size, od), np.float32)
    A = np.zeros((size, ad), np.float32); R = np.zeros(size, np.float32); D = np.zeros(size, np.float32)
    ptr, n = 0, 0
    pi_opt = torch.optim.Adam(ac.pi.parameters(), lr=lr)
    q_opt = torch.optim.Adam(q_params, lr=lr)
    log = {"Q1": [], "Q2": [], "LossQ": [], "LossPi": []}

    def loss_q(b):
        o, a, r, o2, d = b
        q1, q2 = ac.q1(o, a), ac.q2(o, a)
        with torch.no_grad():
            pt = targ.pi(o2)
            eps = torch.clamp(torch.randn_like(pt) * target_noise, -noise_clip, noise_clip)
            a2 = torch.clamp(pt + eps, -lim, lim)
            qt = torch.min(targ.q1(o2, a2), targ.q2(o2, a2))
            backup = r + gamma * (1 - d) * qt
        l = ((q1 - backup) ** 2).mean() + ((q2 - backup) ** 2).mean()
        return l, q1.detach().numpy(), q2.detach().numpy()

    def update(b, timer):
        q_opt.zero_grad()
        l, q1, q2 = loss_q(b)
        l.backward()
        q_opt.step()
        log["LossQ"].append(l.item()); log["Q1"].append(q1); log["Q2"].append(q2)
        if timer % policy_delay == 0:
            for p in q_params:
                p.requires_grad = False
            pi_opt.zero_grad()
            lp = -ac.q1(b[0], ac.pi(b[0])).mean()
            lp.backward()
            pi_opt.step()
            for p in q_params:
                p.requires_grad = True
            log["LossPi"].append(lp.item())
            with torch.no_grad():
                for p, pt in zip(ac.parameters(), targ.parameters()):
                    pt.data.mul_(polyak)
                    pt.data.add_((1 - polyak) * p.data)

    o, _ = env.reset(seed=seed)
    test_env.reset(seed=seed + 10000)
    env.action_space.seed(seed)
    ep_ret, ep_len = 0.0, 0
    t0 = time.time()
    upd_time, n_upd = 0.0, 0
    for t in range(spe * epochs):
        if t > start_steps:
            a = ac.act(torch.as_tensor(o, dtype=torch.float32))
            a = np.clip(a + act_noise * np.random.randn(ad), -lim, lim)
        else:
            a = env.action_space.sample()
        o2, r, term, trunc, _ = env.step(a)
        ep_ret += r; ep_len += 1
        O[ptr], A[ptr], R[ptr], O2[ptr], D[ptr] = o, a, r, o2, float(term)
        ptr = (ptr + 1) % size; n = min(n + 1, size)
        o = o2
        if term or trunc or ep_len == 1000:
            o, _ = env.reset(); ep_ret, ep_len = 0.0, 0
        if t >= update_after and t % update_every == 0:
            u0 = time.time()
            for j in range(update_every):
                idx = np.random.randint(0, n, size=batch)
                b = tuple(torch.as_tensor(x[idx], dtype=torch.float32) for x in (O, A, R, O2, D))
                update(b, j)
                n_upd += 1
            upd_time += time.time() - u0
        if (t + 1) % spe == 0:
            rets = []
            for _ in range(10):
                to, _ = test_env.reset(); done, tr, tl = False, 0.0, 0
                while not done:
                    to, r, te, tt, _ = test_env.step(ac.act(torch.as_tensor(to, dtype=torch.float32)))
                    tr += r; tl += 1; done = te or tt or tl == 1000
                rets.append(tr)
            print(f"epoch {(t + 1) // spe}: AverageTestEpRet {np.mean(rets):.1f}  {time.time() - t0:.1f}s", flush=True)
    wall = time.time() - t0
    print(f"pytorch td3 Pendulum-v1 5x4000 seed 0: {wall:.1f} s wall, {n_upd} updates, {upd_time / n_upd * 1e3:.2f} ms per update")


if __name__ == "__main__":
    main()
