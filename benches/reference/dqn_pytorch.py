# The PyTorch side of the DQN speed ratio, measured in the same session as the Rust bench.
#
# A DQN written for this project from the algorithm's equations, in the shape of CleanRL's
# dqn.py (an nn.Sequential Q-network obs -> [120, 84] ReLU -> one Q per action, a deep-copied
# target network, one Adam, a numpy replay buffer, epsilon-greedy with a linear schedule, one
# gradient step every `update_every` env steps, polyak-averaged (or hard-copied) targets, one
# thread) and with the settings of `cargo bench --bench dqn_cartpole` (the defaults of `spinup-tutor run dqn`):
# Gymnasium CartPole-v1, 25 epochs x 4000 steps, seed 0, greedy test episodes each epoch.
# It is a timing reference only, not part of the tutor.
#
# Run (needs torch and gymnasium in a Python environment):
#   python benches/reference/dqn_pytorch.py [--seed N]
import argparse
import copy
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

torch.set_num_threads(1)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=25)
    p.add_argument("--steps_per_epoch", type=int, default=4000)
    p.add_argument("--replay_size", type=int, default=100000)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--q_lr", type=float, default=1e-3)
    p.add_argument("--q_lr_end", type=lambda s: None if s == "null" else float(s), default=0.0,
                   help="learning rate at the last step, linear from q_lr at start_steps (null: q_lr throughout)")
    p.add_argument("--batch_size", type=int, default=128)
    p.add_argument("--start_steps", type=int, default=1000)
    p.add_argument("--update_every", type=int, default=2)
    p.add_argument("--target_update_every", type=int, default=500)
    p.add_argument("--polyak", type=float, default=0.0)
    p.add_argument("--epsilon_start", type=float, default=1.0)
    p.add_argument("--epsilon_end", type=float, default=0.01)
    p.add_argument("--epsilon_decay_frac", type=float, default=0.1)
    p.add_argument("--loss", choices=["huber", "mse"], default="huber")
    p.add_argument("--hid", type=str, default="120,84")
    p.add_argument("--num_test_episodes", type=int, default=10)
    args = p.parse_args()
    seed = args.seed
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)

    env, test_env = gym.make("CartPole-v1"), gym.make("CartPole-v1")
    od, n_acts = env.observation_space.shape[0], int(env.action_space.n)
    sizes = [od] + [int(h) for h in args.hid.split(",")] + [n_acts]
    layers = []
    for j in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[j], sizes[j + 1]))
        if j < len(sizes) - 2:
            layers.append(nn.ReLU())
    q = nn.Sequential(*layers)
    q_targ = copy.deepcopy(q)
    for prm in q_targ.parameters():
        prm.requires_grad = False
    opt = torch.optim.Adam(q.parameters(), lr=args.q_lr)

    size = args.replay_size
    O = np.zeros((size, od), np.float32)
    O2 = np.zeros((size, od), np.float32)
    A = np.zeros(size, np.int64)
    R = np.zeros(size, np.float32)
    Dn = np.zeros(size, np.float32)
    ptr, n = 0, 0

    total = args.steps_per_epoch * args.epochs
    span = args.epsilon_decay_frac * total

    def epsilon(t):
        if span <= 0:
            return args.epsilon_end
        return args.epsilon_start + min(t / span, 1.0) * (args.epsilon_end - args.epsilon_start)

    def greedy(o):
        with torch.no_grad():
            return int(torch.argmax(q(torch.as_tensor(o, dtype=torch.float32))).item())

    def update(idx):
        o, a = torch.as_tensor(O[idx]), torch.as_tensor(A[idx])
        r, o2, d = torch.as_tensor(R[idx]), torch.as_tensor(O2[idx]), torch.as_tensor(Dn[idx])
        with torch.no_grad():
            # y = r + gamma (1 - d) max_a' Q_targ(s', a')
            y = r + args.gamma * (1 - d) * q_targ(o2).max(dim=1).values
        q_sa = q(o).gather(1, a.unsqueeze(1)).squeeze(1)
        loss = F.smooth_l1_loss(q_sa, y) if args.loss == "huber" else F.mse_loss(q_sa, y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        return loss.item()

    o, _ = env.reset(seed=seed)
    test_env.reset(seed=seed + 10000)
    ep_len = 0
    n_upd = 0
    t0 = time.time()
    for t in range(total):
        eps = epsilon(t)
        if t < args.start_steps or rng.random() < eps:
            a = int(rng.integers(n_acts))
        else:
            a = greedy(o)
        o2, r, term, trunc, _ = env.step(a)
        ep_len += 1
        O[ptr], A[ptr], R[ptr], O2[ptr], Dn[ptr] = o, a, r, o2, float(term)
        ptr = (ptr + 1) % size
        n = min(n + 1, size)
        o = o2
        if term or trunc or ep_len == 1000:
            o, _ = env.reset()
            ep_len = 0
        if t >= args.start_steps:
            if t % args.update_every == 0:
                if args.q_lr_end is not None:
                    # linear from q_lr at start_steps to q_lr_end at the last step
                    frac = min((t - args.start_steps) / max(total - args.start_steps, 1), 1.0)
                    for g in opt.param_groups:
                        g["lr"] = args.q_lr + frac * (args.q_lr_end - args.q_lr)
                update(rng.integers(0, n, size=args.batch_size))
                n_upd += 1
                if args.polyak > 0:
                    # phi_targ <- rho phi_targ + (1 - rho) phi
                    with torch.no_grad():
                        for pt, pp in zip(q_targ.parameters(), q.parameters()):
                            pt.mul_(args.polyak)
                            pt.add_((1 - args.polyak) * pp)
            if args.polyak == 0 and t % args.target_update_every == 0:
                q_targ.load_state_dict(q.state_dict())
        if (t + 1) % args.steps_per_epoch == 0:
            rets = []
            for _ in range(args.num_test_episodes):
                to, _ = test_env.reset()
                done, tr, tl = False, 0.0, 0
                while not done:
                    to, r, te, tt, _ = test_env.step(greedy(to))
                    tr += r
                    tl += 1
                    done = te or tt or tl == 1000
                rets.append(tr)
            print(
                f"epoch {(t + 1) // args.steps_per_epoch}: AverageTestEpRet {np.mean(rets):.1f}  "
                f"epsilon {eps:.3f}  {time.time() - t0:.1f}s",
                flush=True,
            )
    wall = time.time() - t0
    cpu = time.process_time()
    print(
        f"pytorch dqn CartPole-v1 {args.epochs}x{args.steps_per_epoch} seed {seed}: "
        f"{wall:.1f} s wall ({cpu:.1f} s CPU), {n_upd} updates"
    )


if __name__ == "__main__":
    main()
