#!/usr/bin/env python3
"""Gymnasium 1.2.2's side of bench_step.rs: steps per second of gym.make(ID, reset_noise_scale=0)
(plain gym.make(ID) where the constructor has no reset_noise_scale: its own reset noise) on one
thread with uniformly random actions, resetting when an episode ends, per second of this
thread's CPU time, the median of --rounds runs. Prints one JSON line per environment.

Run by scripts/bench-mujoco, in a venv with `pip install "gymnasium[mujoco]==1.2.2" mujoco==3.17.0`.
"""

import argparse
import inspect
import json
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np

# As jointppo_mujoco::ENV_IDS (scripts/bench-mujoco passes those with --envs): the v4 ids, then
# the v5 ones; Gymnasium refuses Pusher-v4 on MuJoCo 3.
TASKS = ["HalfCheetah", "Hopper", "Walker2d", "Ant", "Swimmer", "Humanoid", "InvertedPendulum",
         "InvertedDoublePendulum", "Reacher"]
ENV_IDS = ([f"{t}-v4" for t in TASKS] + ["HumanoidStandup-v4"]
           + [f"{t}-v5" for t in TASKS] + ["Pusher-v5", "HumanoidStandup-v5"])


def make(env_id):
    """gym.make without reset noise where the constructor has the option."""
    module, name = gym.spec(env_id).entry_point.split(":")
    cls = getattr(__import__(module, fromlist=[name]), name)
    if "reset_noise_scale" in inspect.signature(cls.__init__).parameters:
        return gym.make(env_id, reset_noise_scale=0.0)
    return gym.make(env_id)


def steps_per_second(env, actions):
    env.reset(seed=1)
    start = time.thread_time()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.thread_time() - start)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--envs", default=",".join(ENV_IDS))
    args = parser.parse_args()
    # MuJoCo's default handler would also append warnings to MUJOCO_LOG.TXT.
    mujoco.set_mju_user_warning(lambda message: None)
    for env_id in args.envs.split(","):
        env = make(env_id)
        low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
        actions = np.random.default_rng(7).uniform(low, high, size=(args.steps, low.size))
        sps = [steps_per_second(env, actions) for _ in range(args.rounds)]
        print(json.dumps({"bench": "gymnasium", "env": env_id, "steps": args.steps,
                          "sps": statistics.median(sps)}), flush=True)
        env.close()


if __name__ == "__main__":
    main()
