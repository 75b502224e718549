#!/usr/bin/env python3
"""PPO on posefree.VectorEnv in one file, in the manner of CleanRL's ppo.py: a small CNN with the
two 13-way heads of PFRL's discrete actions (rotation op, translation op) and a value head,
trained on one BOP dataset's episodes and evaluated on another's, against the no-op policy.

    PYTHONPATH=build/python /usr/bin/python3 examples/ppo.py TRAIN_DATASET EVAL_DATASET

e.g. two toy datasets from `posefree synth` (different --seed: different images and poses):

    build/tools/posefree synth --out /tmp/toy_train --images 48 --width 320 --height 240 --seed 2
    build/tools/posefree synth --out /tmp/toy_eval --images 16 --width 320 --height 240 --seed 3

The environment's autoreset is Gymnasium's next-step mode: the step after an episode ended
ignores its action and starts a new episode (info["reset"], reward 0). Such steps carry no
transition, so they get no loss; a truncated episode bootstraps from the value of its final
observation (the one next-step mode keeps), a terminated one (IoU reached iou_thr) from zero.
Rewards and the state are the environment's (docs/environment.md); no pose label is used.
"""

import argparse
import json
import time

import numpy as np
import torch
import torch.nn as nn
from torch.distributions import Categorical

import posefree


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("train_dataset", help="BOP dataset folder the episodes are drawn from")
    p.add_argument("eval_dataset", help="BOP dataset folder of the held-out evaluation")
    p.add_argument("--split", default="train", help="split of both datasets (posefree synth writes 'train')")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--num-envs", type=int, default=32, help="episodes stepped together")
    p.add_argument("--num-steps", type=int, default=16, help="steps per episode slot per rollout")
    p.add_argument("--total-timesteps", type=int, default=20480, help="environment steps of training, all slots")
    p.add_argument("--max-steps", type=int, default=16, help="episode length (truncation)")
    p.add_argument("--width", type=int, default=64, help="state width (height: 3/4 of it)")
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--gamma", type=float, default=0.9)
    p.add_argument("--gae-lambda", type=float, default=0.9)
    p.add_argument("--update-epochs", type=int, default=4)
    p.add_argument("--num-minibatches", type=int, default=4)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--eval-episodes", type=int, default=64, help="held-out episodes per policy")
    p.add_argument("--save", help="write the trained agent's state_dict here (torch.save)")
    p.add_argument("--results", help="write the evaluation table here as JSON too")
    return p.parse_args()


def make_env(dataset, args, num_envs, seed):
    # target_channel "mask": the state shows the target mask's crop beside the render's, which a
    # small network learns from in minutes; the paper's box state needs far longer (docs/training.md).
    return posefree.VectorEnv(dataset, num_envs=num_envs, seed=seed, split=args.split, max_steps=args.max_steps,
                              width=args.width, height=args.width * 3 // 4, target_channel="mask",
                              centre_difference=True, continuous_f=True)


def to_input(obs):
    """[B, H, W, 8] uint8 (a view of the env's buffer) -> [B, 8, H, W] float in [0, 1], a copy."""
    return torch.from_numpy(obs).permute(0, 3, 1, 2).float().div_(255.0)


class Agent(nn.Module):
    def __init__(self, channels, height, width, num_ops=13):
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(channels, 16, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=2, padding=1), nn.ReLU(),
            nn.Flatten())
        with torch.no_grad():
            features = self.body(torch.zeros(1, channels, height, width)).shape[1]
        self.body.append(nn.Linear(features, 256))
        self.body.append(nn.ReLU())
        self.rotation = nn.Linear(256, num_ops)
        self.translation = nn.Linear(256, num_ops)
        self.value = nn.Linear(256, 1)
        for head, gain in ((self.rotation, 0.01), (self.translation, 0.01), (self.value, 1.0)):
            nn.init.orthogonal_(head.weight, gain)
            nn.init.zeros_(head.bias)

    def get_value(self, x):
        return self.value(self.body(x)).squeeze(-1)

    def get_action_and_value(self, x, action=None):
        h = self.body(x)
        heads = [Categorical(logits=self.rotation(h)), Categorical(logits=self.translation(h))]
        if action is None:
            action = torch.stack([d.sample() for d in heads], dim=1)
        logprob = sum(d.log_prob(action[:, i]) for i, d in enumerate(heads))
        entropy = sum(d.entropy() for d in heads)
        return action, logprob, entropy, self.value(h).squeeze(-1)

    def greedy(self, x):
        h = self.body(x)
        return torch.stack([self.rotation(h).argmax(1), self.translation(h).argmax(1)], dim=1)


def evaluate(env, policy, episodes, seed):
    """Mean final IoU of `episodes` held-out episodes run to their end with policy(obs) -> int [B, 2],
    from the same starts for every policy (reset(seed) draws them), and their mean initial IoU."""
    initial, final = [], []
    for round_ in range((episodes + env.num_envs - 1) // env.num_envs):
        obs, info = env.reset(seed=seed + round_)
        initial.append(info["iou"].copy())
        end = np.full(env.num_envs, np.nan)
        while np.isnan(end).any():
            obs, _, terminated, truncated, info = env.step(policy(obs))
            ended = (terminated | truncated) & np.isnan(end)
            end[ended] = info["iou"][ended]
        final.append(end)
    return float(np.concatenate(initial)[:episodes].mean()), float(np.concatenate(final)[:episodes].mean())


def main():
    args = parse_args()
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    envs = make_env(args.train_dataset, args, args.num_envs, args.seed)
    B, T = envs.num_envs, args.num_steps
    H, W, C = envs.single_observation_space.shape
    agent = Agent(C, H, W)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)

    obs_buf = torch.zeros((T, B, C, H, W))
    actions = torch.zeros((T, B, 2), dtype=torch.long)
    logprobs, rewards, values = (torch.zeros((T, B)) for _ in range(3))
    valid = torch.zeros((T, B))        # 0 on autoreset steps: their action was ignored
    terminals = torch.zeros((T, B))    # the step ended its episode by reaching the goal
    ends = torch.zeros((T, B))         # the step ended its episode (goal or truncation)

    obs, _ = envs.reset(seed=args.seed)
    next_obs, next_reset = to_input(obs), torch.zeros(B)
    iterations = args.total_timesteps // (B * T)
    start = time.time()
    for iteration in range(1, iterations + 1):
        frac = 1.0 - (iteration - 1.0) / iterations
        optimizer.param_groups[0]["lr"] = frac * args.lr
        episode_iou = []
        rollout_start = time.time()
        for step in range(T):
            obs_buf[step] = next_obs
            valid[step] = 1.0 - next_reset
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
            actions[step], logprobs[step], values[step] = action, logprob, value
            obs, reward, terminated, truncated, info = envs.step(action.numpy())
            rewards[step] = torch.from_numpy(reward)
            terminals[step] = torch.from_numpy(terminated.astype(np.float32))
            ends[step] = torch.from_numpy((terminated | truncated).astype(np.float32))
            episode_iou.extend(info["iou"][terminated | truncated])
            next_obs, next_reset = to_input(obs), torch.from_numpy(info["reset"].astype(np.float32))

        update_start = time.time()
        rollout_time = update_start - rollout_start
        # GAE over the rollout. A step followed by an autoreset step bootstraps from values[t + 1],
        # the value of its episode's final observation; the autoreset step itself has no transition.
        with torch.no_grad():
            next_value = agent.get_value(next_obs)
            advantages = torch.zeros((T, B))
            last = torch.zeros(B)
            for t in reversed(range(T)):
                v_next = next_value if t == T - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * v_next * (1.0 - terminals[t]) - values[t]
                last = delta + args.gamma * args.gae_lambda * (1.0 - ends[t]) * last
                advantages[t] = last
            returns = advantages + values

        b_obs, b_actions = obs_buf.reshape(-1, C, H, W), actions.reshape(-1, 2)
        b_logprobs, b_adv, b_ret = logprobs.reshape(-1), advantages.reshape(-1), returns.reshape(-1)
        b_valid = valid.reshape(-1).bool()
        index = torch.nonzero(b_valid).squeeze(1)
        minibatch = max(1, len(index) // args.num_minibatches)
        for _ in range(args.update_epochs):
            perm = index[torch.randperm(len(index))]
            for lo in range(0, len(perm), minibatch):
                mb = perm[lo:lo + minibatch]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(b_obs[mb], b_actions[mb])
                ratio = (newlogprob - b_logprobs[mb]).exp()
                adv = b_adv[mb]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * (newvalue - b_ret[mb]).pow(2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()

        update_time = time.time() - update_start
        elapsed = time.time() - start
        eta = elapsed / iteration * (iterations - iteration)
        mean_iou = f"{np.mean(episode_iou):.3f}" if episode_iou else "-"
        print(f"iteration {iteration}/{iterations}  steps {iteration * B * T}  reward {rewards[valid.bool()].mean():+.4f}"
              f"  final IoU {mean_iou} ({len(episode_iou)} episodes)  rollout {rollout_time:.1f} s, update {update_time:.1f} s"
              f"  {elapsed:.0f} s, ETA {eta:.0f} s", flush=True)

    if args.save:
        torch.save(agent.state_dict(), args.save)

    eval_env = make_env(args.eval_dataset, args, min(args.eval_episodes, 64), args.seed + 1000)
    agent.eval()
    with torch.no_grad():
        policies = {
            "no-op": lambda obs: np.zeros((len(obs), 2), dtype=np.int64),
            "random": lambda obs: np.random.randint(0, 13, size=(len(obs), 2)),
            "ppo": lambda obs: agent.greedy(to_input(obs)).numpy(),
            "ppo sampled": lambda obs: agent.get_action_and_value(to_input(obs))[0].numpy(),
        }
        results = {name: evaluate(eval_env, policy, args.eval_episodes, seed=12345) for name, policy in policies.items()}
    print(f"held-out episodes: {args.eval_episodes} of {args.max_steps} steps, same starts for every policy")
    print(f"{'policy':12s} {'initial IoU':>12s} {'final IoU':>10s}")
    for name, (initial, final) in results.items():
        print(f"{name:12s} {initial:12.3f} {final:10.3f}")
    if args.results:
        with open(args.results, "w") as f:
            json.dump({name: {"initial_iou": i, "final_iou": x} for name, (i, x) in results.items()}, f, indent=1)


if __name__ == "__main__":
    try:
        main()
    except (ValueError, RuntimeError, OSError) as e:  # bad datasets and settings: the message, no traceback
        raise SystemExit(f"ppo.py: {e}")
