"""The peer of java/run Bench: gym-microrts 0.3.2's own MicroRTSVecEnv (Python, JPype) stepping
a map (basesWorkers10x10 unless a third argument names another map file) against CoacAI with
masked random actions, as its training scripts drive it
(location mask, then the chosen units' action masks). Prints env-steps/s. Run by
scripts/bench-microrts in a throwaway venv; microrts.jar is the same file the Java side uses."""
import sys
import time

import numpy as np
from gym_microrts import microrts_ai
from gym_microrts.envs.vec_env import MicroRTSVecEnv

HEADS = [6, 4, 4, 4, 4, 7, 49]


def masked_random(rng, envs, n):
    units = np.zeros(n, dtype=np.int64)
    locations = np.array(envs.vec_client.getUnitLocationMasks()).reshape(n, -1)
    for i in range(n):
        free = np.flatnonzero(locations[i])
        units[i] = rng.choice(free) if len(free) else 0
    masks = np.array(envs.vec_client.getUnitActionMasks(units)).reshape(n, -1)
    actions = np.zeros((n, 8), dtype=np.int64)
    actions[:, 0] = units
    for i in range(n):
        start = 0
        for k, size in enumerate(HEADS):
            legal = np.flatnonzero(masks[i, start:start + size])
            actions[i, k + 1] = rng.choice(legal) if len(legal) else 0
            start += size
    return actions


def main():
    n, steps = int(sys.argv[1]), int(sys.argv[2])
    map_path = sys.argv[3] if len(sys.argv) > 3 else "maps/10x10/basesWorkers10x10.xml"
    envs = MicroRTSVecEnv(num_envs=n, max_steps=2000, ai2s=[microrts_ai.coacAI] * n,
                          map_path=map_path,
                          reward_weight=np.array([10.0, 1.0, 1.0, 0.2, 1.0, 4.0]))
    rng = np.random.default_rng(1)
    envs.reset()
    for _ in range(100):  # warm up the JVM
        envs.step(masked_random(rng, envs, n))
    t0 = time.perf_counter()
    for _ in range(steps // n):
        envs.step(masked_random(rng, envs, n))
    secs = time.perf_counter() - t0
    print(f"gym-microrts 0.3.2 (Python), {n} envs vs coacai on {map_path}: {steps / secs:.0f} env-steps/s "
          f"({steps} steps in {secs:.1f} s)")
    envs.close()


if __name__ == "__main__":
    main()
