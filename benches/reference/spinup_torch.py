"""PyTorch references of VPG, PPO, DDPG, TD3 and SAC for the fidelity benchmark (issue #16).

Written for this project from the algorithms' equations, in the shape of Spinning Up's PyTorch
implementations: the same network sizes and activations, PyTorch's default layer
initialisation, Adam with its default betas and epsilon, a GAE-lambda buffer with normalised
advantages, PPO's early stop when the approximate KL exceeds 1.5 x target_kl, VPG's single
policy step and 80 value steps, the off-policy schedule (uniform-random actions for start_steps,
updates after update_after steps, update_every gradient steps every update_every env steps),
polyak-averaged targets, TD3's clipped double Q and target policy smoothing, SAC's fixed alpha
with a tanh-squashed Gaussian, one thread. Defaults are Spinning Up's (which are also this
project's: `spinup-tutor run ALGO --help`). Not part of the tutor.

Run (needs torch, scipy and gymnasium; MuJoCo for the MuJoCo envs):
  python benches/reference/spinup_torch.py ppo --env CartPole-v1 --seed 0 --epochs 20 \
      --steps_per_epoch 4000 --out /tmp/ref_ppo_s0
  python benches/reference/spinup_torch.py td3 --env Pendulum-v1 --seed 0 --epochs 5 \
      --steps_per_epoch 4000 --out /tmp/ref_td3_s0 --test_start_seed 1000000
Any hyperparameter of the algorithm can be set as `--NAME VALUE` (`ALGO --help` lists them).

Writes OUT/progress.txt (tab-separated, one row per epoch, written as each epoch ends, with
this project's column names) and OUT/config.json.

Time limits: by default an episode cut by the environment's time limit (Gymnasium's
`truncated`) or by max_ep_len is bootstrapped with V(s_T), as this project does. With
`--no-bootstrap-trunc` a truncation counts as the episode's end (value 0), as it did in the gym
of Spinning Up's time, where a time limit returned done=True.
V(s_T) is computed without drawing an action (Spinning Up's `ac.step` draws one too, which only
shifts the random stream), so `ppo --env CartPole-v1` repeats the numbers of
`benches/reference/ppo_pytorch_seeds.py boot` for the same seed.

Off-policy test episodes: with `--test_start_seed B`, test episode j of every epoch starts from
`test_env.reset(seed=B + j)`, so both sides of the benchmark are tested on the same fixed start
states; without it the test env is seeded once with seed + 10000 (as this project does) and
then reset without a seed. So run without it, `td3 --env Pendulum-v1 --seed 0` repeats the
numbers of `benches/reference/td3_pytorch.py` (checked: AverageTestEpRet -425.5, -112.5 in
epochs 1 and 2 on both).
"""

import argparse
import copy
import json
import math
import os
import sys
import time

import numpy as np
import scipy.signal
import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.distributions import Categorical, Normal

import gymnasium as gym

ON_POLICY = ("vpg", "ppo")
OFF_POLICY = ("ddpg", "td3", "sac")

# Spinning Up's defaults (hid/act are ac_kwargs' hidden_sizes and activation).
COMMON_ON = dict(hid="64,64", act="tanh", gamma=0.99, lam=0.97, pi_lr=3e-4, vf_lr=1e-3,
                 train_v_iters=80, max_ep_len=1000)
COMMON_OFF = dict(hid="256,256", act="relu", gamma=0.99, polyak=0.995, batch_size=100,
                  start_steps=10000, update_after=1000, update_every=50, num_test_episodes=10,
                  max_ep_len=1000, replay_size=1000000)
DEFAULTS = {
    "vpg": dict(COMMON_ON),
    "ppo": dict(COMMON_ON, clip_ratio=0.2, train_pi_iters=80, target_kl=0.01),
    "ddpg": dict(COMMON_OFF, pi_lr=1e-3, q_lr=1e-3, act_noise=0.1),
    "td3": dict(COMMON_OFF, pi_lr=1e-3, q_lr=1e-3, act_noise=0.1, target_noise=0.2,
                noise_clip=0.5, policy_delay=2),
    "sac": dict(COMMON_OFF, lr=1e-3, alpha=0.2),
}

COLUMNS = {
    "vpg": ["Epoch", "AverageEpRet", "StdEpRet", "MaxEpRet", "MinEpRet", "EpLen", "AverageVVals",
            "StdVVals", "MaxVVals", "MinVVals", "TotalEnvInteracts", "LossPi", "LossV",
            "DeltaLossPi", "DeltaLossV", "Entropy", "KL", "Time"],
    "ppo": ["Epoch", "AverageEpRet", "StdEpRet", "MaxEpRet", "MinEpRet", "EpLen", "AverageVVals",
            "StdVVals", "MaxVVals", "MinVVals", "TotalEnvInteracts", "LossPi", "LossV",
            "DeltaLossPi", "DeltaLossV", "Entropy", "KL", "ClipFrac", "StopIter", "Time"],
}
_OFF_HEAD = ["Epoch", "AverageEpRet", "StdEpRet", "MaxEpRet", "MinEpRet", "AverageTestEpRet",
             "StdTestEpRet", "MaxTestEpRet", "MinTestEpRet", "EpLen", "TestEpLen",
             "TotalEnvInteracts"]
_STATS = lambda k: ["Average" + k, "Std" + k, "Max" + k, "Min" + k]
COLUMNS["ddpg"] = _OFF_HEAD + _STATS("QVals") + ["LossPi", "LossQ", "Time"]
COLUMNS["td3"] = _OFF_HEAD + _STATS("Q1Vals") + _STATS("Q2Vals") + ["LossPi", "LossQ", "Time"]
COLUMNS["sac"] = (_OFF_HEAD + _STATS("Q1Vals") + _STATS("Q2Vals") + _STATS("LogPi")
                  + ["LossPi", "LossQ", "Alpha", "Time"])

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "sigmoid": nn.Sigmoid,
               "softplus": nn.Softplus, "leaky_relu": nn.LeakyReLU, "identity": nn.Identity}


# ----------------------------------------------------------------------------------------------
# Logging


class Progress:
    """Collects an epoch's values and appends one tab-separated row per epoch to progress.txt."""

    def __init__(self, out_dir, columns):
        os.makedirs(out_dir, exist_ok=True)
        self.columns = columns
        self.f = open(os.path.join(out_dir, "progress.txt"), "w")
        self.f.write("\t".join(columns) + "\n")
        self.f.flush()
        self.stored = {}
        self.row = {}

    def store(self, key, values):
        self.stored.setdefault(key, []).append(np.asarray(values, dtype=np.float64).ravel())

    def stats(self, key, with_min_max=True, average_only=False):
        v = np.concatenate(self.stored.get(key, [np.zeros(0)]))
        mean = float(v.mean()) if v.size else float("nan")
        if average_only:
            self.row[key] = mean
            return
        self.row["Average" + key] = mean
        self.row["Std" + key] = float(v.std()) if v.size else float("nan")
        if with_min_max:
            self.row["Max" + key] = float(v.max()) if v.size else float("nan")
            self.row["Min" + key] = float(v.min()) if v.size else float("nan")

    def value(self, key, v):
        self.row[key] = v if isinstance(v, int) else float(v)

    def dump(self):
        missing = [c for c in self.columns if c not in self.row]
        if missing:
            raise RuntimeError(f"progress row lacks columns {missing}")
        self.f.write("\t".join(repr(self.row[c]) for c in self.columns) + "\n")
        self.f.flush()
        summary = "  ".join(f"{c} {self.row[c]:.4g}" for c in ("Epoch", "AverageEpRet",
                            "AverageTestEpRet", "Time") if c in self.row)
        print(summary, flush=True)
        self.stored, self.row = {}, {}

    def close(self):
        self.f.close()


# ----------------------------------------------------------------------------------------------
# Networks


def mlp(sizes, activation, output_activation=nn.Identity):
    layers = []
    for j in range(len(sizes) - 1):
        act = activation if j < len(sizes) - 2 else output_activation
        layers += [nn.Linear(sizes[j], sizes[j + 1]), act()]
    return nn.Sequential(*layers)


class CategoricalPolicy(nn.Module):
    def __init__(self, obs_dim, n, hid, act):
        super().__init__()
        self.logits_net = mlp([obs_dim] + hid + [n], act)

    def dist(self, obs):
        return Categorical(logits=self.logits_net(obs))

    @staticmethod
    def log_prob(d, a):
        return d.log_prob(a)


class GaussianPolicy(nn.Module):
    """Diagonal Gaussian with a state-independent log-std, initialised at -0.5."""

    def __init__(self, obs_dim, act_dim, hid, act):
        super().__init__()
        self.log_std = nn.Parameter(torch.full((act_dim,), -0.5, dtype=torch.float32))
        self.mu_net = mlp([obs_dim] + hid + [act_dim], act)

    def dist(self, obs):
        return Normal(self.mu_net(obs), torch.exp(self.log_std))

    @staticmethod
    def log_prob(d, a):
        return d.log_prob(a).sum(axis=-1)


class OnPolicyAC(nn.Module):
    def __init__(self, obs_space, act_space, hid, act):
        super().__init__()
        obs_dim = obs_space.shape[0]
        if isinstance(act_space, gym.spaces.Box):
            self.pi = GaussianPolicy(obs_dim, act_space.shape[0], hid, act)
        elif isinstance(act_space, gym.spaces.Discrete):
            self.pi = CategoricalPolicy(obs_dim, int(act_space.n), hid, act)
        else:
            raise SystemExit(f"error: action space {act_space} is neither Box nor Discrete")
        self.v = mlp([obs_dim] + hid + [1], act)

    def value(self, obs):
        return torch.squeeze(self.v(obs), -1)

    def step(self, obs):
        with torch.no_grad():
            d = self.pi.dist(obs)
            a = d.sample()
            return a.numpy(), self.value(obs).item(), self.pi.log_prob(d, a).item()


class DeterministicActor(nn.Module):
    def __init__(self, obs_dim, act_dim, hid, act, act_limit):
        super().__init__()
        self.net = mlp([obs_dim] + hid + [act_dim], act, nn.Tanh)
        self.act_limit = act_limit

    def forward(self, obs):
        return self.act_limit * self.net(obs)


class QFunction(nn.Module):
    def __init__(self, obs_dim, act_dim, hid, act):
        super().__init__()
        self.net = mlp([obs_dim + act_dim] + hid + [1], act)

    def forward(self, obs, a):
        return torch.squeeze(self.net(torch.cat([obs, a], dim=-1)), -1)


LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


class SquashedGaussianActor(nn.Module):
    """a = act_limit * tanh(u), u ~ N(mu(s), sigma(s)); log pi corrected for the tanh."""

    def __init__(self, obs_dim, act_dim, hid, act, act_limit):
        super().__init__()
        self.trunk = mlp([obs_dim] + hid, act, act)
        self.mu = nn.Linear(hid[-1], act_dim)
        self.log_std = nn.Linear(hid[-1], act_dim)
        self.act_limit = act_limit

    def forward(self, obs, deterministic=False, with_logprob=True):
        h = self.trunk(obs)
        mu = self.mu(h)
        std = torch.exp(torch.clamp(self.log_std(h), LOG_STD_MIN, LOG_STD_MAX))
        d = Normal(mu, std)
        u = mu if deterministic else d.rsample()
        logp = None
        if with_logprob:
            # log tanh'(u) = log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), stable for big |u|.
            log_dtanh = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
            logp = d.log_prob(u).sum(-1) - log_dtanh.sum(-1)
        return self.act_limit * torch.tanh(u), logp


class OffPolicyAC(nn.Module):
    def __init__(self, algo, obs_dim, act_dim, hid, act, act_limit):
        super().__init__()
        if algo == "sac":
            self.pi = SquashedGaussianActor(obs_dim, act_dim, hid, act, act_limit)
        else:
            self.pi = DeterministicActor(obs_dim, act_dim, hid, act, act_limit)
        self.q1 = QFunction(obs_dim, act_dim, hid, act)
        if algo in ("td3", "sac"):
            self.q2 = QFunction(obs_dim, act_dim, hid, act)
        self.algo = algo

    def act(self, obs, deterministic=False):
        with torch.no_grad():
            if self.algo == "sac":
                a, _ = self.pi(obs, deterministic, False)
            else:
                a = self.pi(obs)
            return a.numpy()


# ----------------------------------------------------------------------------------------------
# On-policy: VPG and PPO


def discount_cumsum(x, discount):
    """y[t] = sum_k discount^k x[t+k]."""
    return scipy.signal.lfilter([1], [1, float(-discount)], x[::-1], axis=0)[::-1]


class GAEBuffer:
    def __init__(self, obs_dim, act_shape, act_dtype, size, gamma, lam):
        self.obs = np.zeros((size, obs_dim), np.float32)
        self.act = np.zeros((size,) + act_shape, act_dtype)
        self.rew = np.zeros(size, np.float32)
        self.val = np.zeros(size, np.float32)
        self.logp = np.zeros(size, np.float32)
        self.adv = np.zeros(size, np.float32)
        self.ret = np.zeros(size, np.float32)
        self.gamma, self.lam = gamma, lam
        self.ptr, self.path_start, self.size = 0, 0, size

    def store(self, o, a, r, v, logp):
        assert self.ptr < self.size
        self.obs[self.ptr], self.act[self.ptr], self.rew[self.ptr] = o, a, r
        self.val[self.ptr], self.logp[self.ptr] = v, logp
        self.ptr += 1

    def finish_path(self, last_val):
        sl = slice(self.path_start, self.ptr)
        rews = np.append(self.rew[sl], last_val)
        vals = np.append(self.val[sl], last_val)
        deltas = rews[:-1] + self.gamma * vals[1:] - vals[:-1]
        self.adv[sl] = discount_cumsum(deltas, self.gamma * self.lam)
        self.ret[sl] = discount_cumsum(rews, self.gamma)[:-1]
        self.path_start = self.ptr

    def get(self):
        assert self.ptr == self.size
        self.ptr, self.path_start = 0, 0
        adv = (self.adv - self.adv.mean()) / self.adv.std()
        return {k: torch.as_tensor(v) for k, v in
                dict(obs=self.obs, act=self.act, ret=self.ret, adv=adv, logp=self.logp).items()}


def run_on_policy(algo, env_id, seed, epochs, spe, hp, out, bootstrap_trunc):
    torch.manual_seed(seed)
    np.random.seed(seed)
    env = gym.make(env_id)
    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise SystemExit(f"error: {env_id}'s observations are not a flat Box: {obs_space}")
    hid, act = hp["hid"], ACTIVATIONS[hp["act"]]
    ac = OnPolicyAC(obs_space, act_space, hid, act)
    discrete = isinstance(act_space, gym.spaces.Discrete)
    buf = GAEBuffer(obs_space.shape[0], () if discrete else act_space.shape,
                    np.int64 if discrete else np.float32, spe, hp["gamma"], hp["lam"])
    pi_opt = torch.optim.Adam(ac.pi.parameters(), lr=hp["pi_lr"])
    v_opt = torch.optim.Adam(ac.v.parameters(), lr=hp["vf_lr"])
    log = Progress(out, COLUMNS[algo])

    def loss_pi(data):
        d = ac.pi.dist(data["obs"])
        logp = ac.pi.log_prob(d, data["act"])
        info = dict(kl=(data["logp"] - logp).mean().item(), ent=d.entropy().mean().item())
        if algo == "vpg":
            return -(logp * data["adv"]).mean(), info
        ratio = torch.exp(logp - data["logp"])
        c = hp["clip_ratio"]
        clipped = torch.clamp(ratio, 1 - c, 1 + c) * data["adv"]
        info["cf"] = ((ratio > 1 + c) | (ratio < 1 - c)).float().mean().item()
        return -(torch.min(ratio * data["adv"], clipped)).mean(), info

    def loss_v(data):
        return ((ac.value(data["obs"]) - data["ret"]) ** 2).mean()

    def update():
        data = buf.get()
        with torch.no_grad():
            pi_old, _ = loss_pi(data)
            v_old = loss_v(data).item()
        pi_old = pi_old.item()
        if algo == "vpg":
            pi_opt.zero_grad()
            l, _ = loss_pi(data)
            l.backward()
            pi_opt.step()
            with torch.no_grad():
                l_new, info = loss_pi(data)  # KL and entropy of the policy after its step
            l_last = l_new.item()
        else:
            stop = hp["train_pi_iters"] - 1  # the last step's index when KL never stops it
            for i in range(hp["train_pi_iters"]):
                pi_opt.zero_grad()
                l, info = loss_pi(data)
                if info["kl"] > 1.5 * hp["target_kl"]:
                    stop = i
                    break
                l.backward()
                pi_opt.step()
            l_last = l.item()
            log.value("ClipFrac", info["cf"])
            log.value("StopIter", stop)
        for _ in range(hp["train_v_iters"]):
            v_opt.zero_grad()
            lv = loss_v(data)
            lv.backward()
            v_opt.step()
        log.value("LossPi", pi_old)
        log.value("LossV", v_old)
        log.value("DeltaLossPi", l_last - pi_old)
        log.value("DeltaLossV", lv.item() - v_old)
        log.value("KL", info["kl"])
        log.value("Entropy", info["ent"])

    t0 = time.time()
    o, _ = env.reset(seed=seed)
    ep_ret, ep_len = 0.0, 0
    max_ep_len = hp["max_ep_len"]
    for epoch in range(epochs):
        for t in range(spe):
            a, v, logp = ac.step(torch.as_tensor(o, dtype=torch.float32))
            o2, r, term, trunc, _ = env.step(a.item() if discrete else a)
            ep_ret += r
            ep_len += 1
            buf.store(o, a, r, v, logp)
            log.store("VVals", [v])
            o = o2
            epoch_ended = t == spe - 1
            if bootstrap_trunc:
                # A time limit cuts the episode; the state it reached still has value.
                terminal = term or trunc or ep_len == max_ep_len
                boot = not term
            else:
                # The gym of Spinning Up's time: a time limit said done=True.
                done = term or trunc
                timeout = ep_len == max_ep_len
                terminal = done or timeout
                boot = timeout or epoch_ended
            if terminal or epoch_ended:
                if boot:
                    with torch.no_grad():
                        last = ac.value(torch.as_tensor(o, dtype=torch.float32)).item()
                else:
                    last = 0.0
                buf.finish_path(last)
                if terminal:
                    log.store("EpRet", [ep_ret])
                    log.store("EpLen", [ep_len])
                o, _ = env.reset()
                ep_ret, ep_len = 0.0, 0
        update()
        log.value("Epoch", epoch)
        log.stats("EpRet")
        log.stats("EpLen", average_only=True)
        log.stats("VVals")
        log.value("TotalEnvInteracts", (epoch + 1) * spe)
        log.value("Time", time.time() - t0)
        log.dump()
    log.close()


# ----------------------------------------------------------------------------------------------
# Off-policy: DDPG, TD3, SAC


class ReplayBuffer:
    def __init__(self, obs_dim, act_dim, size):
        self.o = np.zeros((size, obs_dim), np.float32)
        self.o2 = np.zeros((size, obs_dim), np.float32)
        self.a = np.zeros((size, act_dim), np.float32)
        self.r = np.zeros(size, np.float32)
        self.d = np.zeros(size, np.float32)
        self.ptr, self.n, self.max = 0, 0, size

    def store(self, o, a, r, o2, d):
        i = self.ptr
        self.o[i], self.a[i], self.r[i], self.o2[i], self.d[i] = o, a, r, o2, d
        self.ptr = (i + 1) % self.max
        self.n = min(self.n + 1, self.max)

    def sample(self, batch):
        idx = np.random.randint(0, self.n, size=batch)
        return tuple(torch.as_tensor(x[idx]) for x in (self.o, self.a, self.r, self.o2, self.d))


def run_off_policy(algo, env_id, seed, epochs, spe, hp, out, test_start_seed):
    torch.manual_seed(seed)
    np.random.seed(seed)
    env, test_env = gym.make(env_id), gym.make(env_id)
    if not isinstance(env.action_space, gym.spaces.Box):
        raise SystemExit(f"error: {algo} needs Box actions; {env_id} has {env.action_space}")
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    act_limit = float(env.action_space.high[0])
    hid, act = hp["hid"], ACTIVATIONS[hp["act"]]
    ac = OffPolicyAC(algo, obs_dim, act_dim, hid, act, act_limit)
    targ = copy.deepcopy(ac)
    for p in targ.parameters():
        p.requires_grad = False
    q_nets = [ac.q1] + ([ac.q2] if algo in ("td3", "sac") else [])
    q_params = [p for q in q_nets for p in q.parameters()]
    buf = ReplayBuffer(obs_dim, act_dim, int(hp["replay_size"]))
    pi_lr = hp["lr"] if algo == "sac" else hp["pi_lr"]
    q_lr = hp["lr"] if algo == "sac" else hp["q_lr"]
    pi_opt = torch.optim.Adam(ac.pi.parameters(), lr=pi_lr)
    q_opt = torch.optim.Adam(q_params, lr=q_lr)
    gamma, polyak = hp["gamma"], hp["polyak"]
    log = Progress(out, COLUMNS[algo])

    def q_loss(o, a, r, o2, d):
        with torch.no_grad():
            if algo == "ddpg":
                q_next = targ.q1(o2, targ.pi(o2))
            elif algo == "td3":
                a_t = targ.pi(o2)
                eps = torch.clamp(torch.randn_like(a_t) * hp["target_noise"],
                                  -hp["noise_clip"], hp["noise_clip"])
                a2 = torch.clamp(a_t + eps, -act_limit, act_limit)
                q_next = torch.min(targ.q1(o2, a2), targ.q2(o2, a2))
            else:  # sac: next action from the current policy, entropy bonus in the target
                a2, logp2 = ac.pi(o2)
                q_next = torch.min(targ.q1(o2, a2), targ.q2(o2, a2)) - hp["alpha"] * logp2
            backup = r + gamma * (1 - d) * q_next
        qs = [q(o, a) for q in q_nets]
        loss = sum(((q - backup) ** 2).mean() for q in qs)
        return loss, [q.detach().numpy() for q in qs]

    def pi_loss(o):
        if algo == "sac":
            a, logp = ac.pi(o)
            q = torch.min(ac.q1(o, a), ac.q2(o, a))
            return (hp["alpha"] * logp - q).mean(), logp.detach().numpy()
        return -ac.q1(o, ac.pi(o)).mean(), None

    def update(batch, timer):
        o = batch[0]
        q_opt.zero_grad()
        lq, qvals = q_loss(*batch)
        lq.backward()
        q_opt.step()
        log.store("LossQ", [lq.item()])
        if algo == "ddpg":
            log.store("QVals", qvals[0])
        else:
            log.store("Q1Vals", qvals[0])
            log.store("Q2Vals", qvals[1])
        if algo == "td3" and timer % hp["policy_delay"] != 0:
            return
        # The policy step must not move the Q-networks: freeze them meanwhile.
        for p in q_params:
            p.requires_grad = False
        pi_opt.zero_grad()
        lp, logp = pi_loss(o)
        lp.backward()
        pi_opt.step()
        for p in q_params:
            p.requires_grad = True
        log.store("LossPi", [lp.item()])
        if logp is not None:
            log.store("LogPi", logp)
        with torch.no_grad():
            for p, p_t in zip(ac.parameters(), targ.parameters()):
                p_t.mul_(polyak)
                p_t.add_((1 - polyak) * p)

    def get_action(o, noise):
        a = ac.act(torch.as_tensor(o, dtype=torch.float32), deterministic=False)
        if noise > 0:
            a = a + noise * np.random.randn(act_dim)
        return np.clip(a, -act_limit, act_limit).astype(np.float32)

    def test_actions(o):
        return ac.act(torch.as_tensor(o, dtype=torch.float32), deterministic=True)

    max_ep_len = hp["max_ep_len"]
    if test_start_seed is None:
        test_env.reset(seed=seed + 10000)

    def test_agent():
        for j in range(int(hp["num_test_episodes"])):
            if test_start_seed is None:
                to, _ = test_env.reset()
            else:
                to, _ = test_env.reset(seed=test_start_seed + j)
            tr, tl = 0.0, 0
            while True:
                to, r, te, tt, _ = test_env.step(test_actions(to))
                tr += r
                tl += 1
                if te or tt or tl == max_ep_len:
                    break
            log.store("TestEpRet", [tr])
            log.store("TestEpLen", [tl])

    act_noise = hp.get("act_noise", 0.0)  # SAC explores with its own stochastic policy
    t0 = time.time()
    o, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    ep_ret, ep_len = 0.0, 0
    for t in range(epochs * spe):
        if t > hp["start_steps"]:
            a = get_action(o, act_noise)
        else:
            a = env.action_space.sample()
        o2, r, term, trunc, _ = env.step(a)
        ep_ret += r
        ep_len += 1
        # d = terminated only: a time limit is no true end, the next state still has value.
        buf.store(o, a, r, o2, float(term))
        o = o2
        if term or trunc or ep_len == max_ep_len:
            log.store("EpRet", [ep_ret])
            log.store("EpLen", [ep_len])
            o, _ = env.reset()
            ep_ret, ep_len = 0.0, 0
        if t >= hp["update_after"] and t % hp["update_every"] == 0:
            for j in range(hp["update_every"]):
                update(buf.sample(hp["batch_size"]), j)
        if (t + 1) % spe == 0:
            test_agent()
            log.value("Epoch", (t + 1) // spe)
            log.stats("EpRet")
            log.stats("TestEpRet")
            log.stats("EpLen", average_only=True)
            log.stats("TestEpLen", average_only=True)
            log.value("TotalEnvInteracts", t + 1)
            if algo == "ddpg":
                log.stats("QVals")
            else:
                log.stats("Q1Vals")
                log.stats("Q2Vals")
            if algo == "sac":
                log.stats("LogPi")
                log.value("Alpha", hp["alpha"])
            log.stats("LossPi", average_only=True)
            log.stats("LossQ", average_only=True)
            log.value("Time", time.time() - t0)
            log.dump()
    log.close()


# ----------------------------------------------------------------------------------------------
# Command line


def parse_hid(s):
    try:
        hid = [int(x) for x in s.strip("[]() ").split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--hid wants sizes like 64,64 or [64,64], got {s!r}")
    if not hid or min(hid) < 1:
        raise argparse.ArgumentTypeError(f"--hid wants positive sizes like 64,64, got {s!r}")
    return hid


def parse_args(argv):
    if not argv or argv[0] not in DEFAULTS:
        choices = ", ".join(DEFAULTS)
        got = f"got {argv[0]!r}" if argv else "got nothing"
        print(f"usage: spinup_torch.py ALGO --env ID ... (ALGO one of {choices}; {got})",
              file=sys.stderr)
        sys.exit(2)
    algo = argv[0]
    p = argparse.ArgumentParser(
        prog=f"spinup_torch.py {algo}",
        description=f"PyTorch reference {algo.upper()} (Spinning Up's shape)")
    p.add_argument("--env", required=True, help="Gymnasium environment id")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, required=True)
    p.add_argument("--steps_per_epoch", type=int, default=4000)
    p.add_argument("--out", required=True, help="directory for progress.txt and config.json")
    if algo in OFF_POLICY:
        p.add_argument("--test_start_seed", type=int, default=None,
                       help="test episode j of every epoch starts from reset(seed=B + j)")
    else:
        p.add_argument("--no-bootstrap-trunc", dest="bootstrap_trunc", action="store_false",
                       help="count a time-limit truncation as the episode's end (value 0)")
    for k, v in DEFAULTS[algo].items():
        kind = parse_hid if k == "hid" else type(v)
        p.add_argument("--" + k, type=kind, default=parse_hid(v) if k == "hid" else v,
                       help=f"default {v}")
    a = p.parse_args(argv[1:])
    if a.act not in ACTIVATIONS:
        p.error(f"--act must be one of {', '.join(ACTIVATIONS)}, got {a.act!r}")
    if a.epochs < 1 or a.steps_per_epoch < 1:
        p.error("--epochs and --steps_per_epoch must be at least 1")
    return algo, a


def main(argv):
    algo, a = parse_args(argv)
    torch.set_num_threads(1)
    # Argument checks off, as in the torch of Spinning Up's time (they cost per-step time only).
    torch.distributions.Distribution.set_default_validate_args(False)
    hp = {k: getattr(a, k) for k in DEFAULTS[algo]}
    try:
        gym.spec(a.env)
    except gym.error.Error as e:
        raise SystemExit(f"error: unknown environment {a.env!r} ({e}); pass a Gymnasium id "
                         "such as CartPole-v1 or Pendulum-v1")
    os.makedirs(a.out, exist_ok=True)
    config = dict(algo=algo, env=a.env, seed=a.seed, epochs=a.epochs,
                  steps_per_epoch=a.steps_per_epoch, **hp)
    if algo in OFF_POLICY:
        config["test_start_seed"] = a.test_start_seed
    else:
        config["bootstrap_trunc"] = a.bootstrap_trunc
    config["torch"] = torch.__version__
    config["gymnasium"] = gym.__version__
    with open(os.path.join(a.out, "config.json"), "w") as f:
        json.dump(config, f, indent=2)
    if algo in ON_POLICY:
        run_on_policy(algo, a.env, a.seed, a.epochs, a.steps_per_epoch, hp, a.out,
                      a.bootstrap_trunc)
    else:
        run_off_policy(algo, a.env, a.seed, a.epochs, a.steps_per_epoch, hp, a.out,
                       a.test_start_seed)


if __name__ == "__main__":
    main(sys.argv[1:])
