/*
 * train_c_env: a compound-action environment written in C, trained through the agent API.
 *
 * "Pair lock": each step shows a code c in {0, 1, 2} and a blocked choice k (both one-hot).
 * The action is two sub-actions (a0, a1), each in {0, 1, 2}; a0 = k is illegal (masked out).
 * The step pays 1 when (a0 + a1) mod 3 == c, else 0. So the right a1 depends on the a0 taken,
 * which the mask moves around: the sub-actions are correlated. An episode is truncated after
 * 8 steps, and terminates early after 3 misses. A uniformly random policy hits 1/3 of the
 * time; the trained agent must hit at least 90% greedily, after a save and a reload.
 *
 * Usage: train_c_env [--quick] [checkpoint path]
 *   --quick: a short run (two updates) that checks the plumbing but not the threshold, for
 *   running under Valgrind.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "jointppo.h"

#define NUM_ENVS 8
#define NUM_STEPS 32
#define OBS_DIM 6
#define N_SUB 2
#define CHOICES 3
#define MASK_LEN (2 * CHOICES)
#define EPISODE_STEPS 8
#define MAX_MISSES 3
#define THRESHOLD 0.9

static const char CONFIG[] =
    "seed = 7\n"
    "total_timesteps = %ld\n"
    "num_envs = 8\n"
    "num_steps = 32\n"
    "obs_dim = 6\n"
    "\n"
    "[action]\n"
    "kind = \"discrete\"\n"
    "heads = [3, 3]\n"
    "\n"
    "[loss]\n"
    "kind = \"mix-ratio\"\n"
    "w = 0.5\n"
    "\n"
    "[ppo]\n"
    "learning_rate = 0.003\n"
    "num_minibatches = 4\n"
    "update_epochs = 4\n"
    "ent_coef = 0.01\n"
    "norm_reward = false\n"
    "\n"
    "[network]\n"
    "kind = \"mlp\"\n"
    "hidden = [32, 32]\n";

/* Exits with the library's message when a call fails. */
static void check(int32_t rc, const char *what) {
  if (rc != JP_OK) {
    fprintf(stderr, "train_c_env: %s failed with %d: %s\n", what, rc, jp_last_error());
    exit(1);
  }
}

/* ---- the environment ---- */

typedef struct PairLock {
  uint64_t rng;
  int code, blocked, t, misses;
} PairLock;

static unsigned below(uint64_t *state, unsigned n) { /* splitmix64 */
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return (unsigned)((z ^ (z >> 31)) % n);
}

static void draw(PairLock *env) {
  env->code = (int)below(&env->rng, CHOICES);
  env->blocked = (int)below(&env->rng, CHOICES);
}

static void env_reset(PairLock *env) {
  env->t = env->misses = 0;
  draw(env);
}

static void env_observe(const PairLock *env, float *obs, uint8_t *mask) {
  for (int i = 0; i < CHOICES; i++) {
    obs[i] = (float)(i == env->code);
    obs[CHOICES + i] = (float)(i == env->blocked);
    mask[i] = (uint8_t)(i != env->blocked); /* head 0 */
    mask[CHOICES + i] = 1;                  /* head 1 */
  }
}

/* Applies (a0, a1); returns the reward and sets *terminated / *truncated. */
static float env_step(PairLock *env, int a0, int a1, uint8_t *terminated, uint8_t *truncated) {
  float reward = (a0 != env->blocked && (a0 + a1) % CHOICES == env->code) ? 1.0f : 0.0f;
  env->misses += reward == 0.0f;
  env->t++;
  *terminated = env->misses >= MAX_MISSES;
  *truncated = !*terminated && env->t >= EPISODE_STEPS;
  draw(env);
  return reward;
}

/* ---- training and evaluation ---- */

typedef struct Batch {
  float obs[NUM_ENVS * OBS_DIM];
  uint8_t masks[NUM_ENVS * MASK_LEN];
  float actions[NUM_ENVS * N_SUB];
} Batch;

static void observe_all(const PairLock *envs, Batch *b) {
  for (int e = 0; e < NUM_ENVS; e++)
    env_observe(&envs[e], &b->obs[e * OBS_DIM], &b->masks[e * MASK_LEN]);
}

static void train(JpAgent *agent, long total_steps) {
  PairLock envs[NUM_ENVS];
  Batch b;
  float rewards[NUM_ENVS], final_obs[NUM_ENVS * OBS_DIM], logp[NUM_ENVS * N_SUB];
  uint8_t terminated[NUM_ENVS], truncated[NUM_ENVS], unused_mask[MASK_LEN];
  for (int e = 0; e < NUM_ENVS; e++) {
    envs[e].rng = 1000u + (uint64_t)e;
    env_reset(&envs[e]);
  }
  observe_all(envs, &b);
  for (long step = 0; step < total_steps / NUM_ENVS; step++) {
    check(jp_agent_act(agent, NUM_ENVS, b.obs, sizeof b.obs / sizeof(float), b.masks, sizeof b.masks,
                       b.actions, NUM_ENVS * N_SUB, logp, NUM_ENVS * N_SUB, NULL, 0),
          "jp_agent_act");
    for (int e = 0; e < NUM_ENVS; e++) {
      rewards[e] = env_step(&envs[e], (int)b.actions[e * N_SUB], (int)b.actions[e * N_SUB + 1],
                            &terminated[e], &truncated[e]);
      /* The state after the step: what a truncated episode bootstraps from. */
      env_observe(&envs[e], &final_obs[e * OBS_DIM], unused_mask);
      if (terminated[e] || truncated[e]) env_reset(&envs[e]);
    }
    /* The next observations (new episodes where one ended), which an update bootstraps from. */
    observe_all(envs, &b);
    check(jp_agent_observe(agent, rewards, terminated, truncated, NUM_ENVS, b.obs,
                           NUM_ENVS * OBS_DIM, final_obs, NUM_ENVS * OBS_DIM, NULL),
          "jp_agent_observe");
  }
}

/* Fraction of `steps` steps per environment that hit: greedy actions of `agent`, or uniformly
 * random legal ones when `agent` is NULL. */
static double hit_rate(JpAgent *agent, int steps_per_env) {
  PairLock envs[NUM_ENVS];
  Batch b;
  uint64_t rng = 99;
  long hits = 0;
  for (int e = 0; e < NUM_ENVS; e++) {
    envs[e].rng = 5000u + (uint64_t)e;
    env_reset(&envs[e]);
  }
  for (int t = 0; t < steps_per_env; t++) {
    observe_all(envs, &b);
    if (agent)
      check(jp_agent_act_greedy(agent, NUM_ENVS, b.obs, NUM_ENVS * OBS_DIM, b.masks, sizeof b.masks,
                                b.actions, NUM_ENVS * N_SUB, NULL, 0, NULL, 0),
            "jp_agent_act_greedy");
    for (int e = 0; e < NUM_ENVS; e++) {
      if (!agent) {
        int a0 = (envs[e].blocked + 1 + (int)below(&rng, CHOICES - 1)) % CHOICES;
        b.actions[e * N_SUB] = (float)a0;
        b.actions[e * N_SUB + 1] = (float)below(&rng, CHOICES);
      }
      uint8_t terminated, truncated;
      hits += env_step(&envs[e], (int)b.actions[e * N_SUB], (int)b.actions[e * N_SUB + 1],
                       &terminated, &truncated) > 0.0f;
      if (terminated || truncated) env_reset(&envs[e]);
    }
  }
  return (double)hits / (double)(steps_per_env * NUM_ENVS);
}

/* Whether two agents act greedily alike on every state of the environment. */
static int same_greedy_policy(JpAgent *a, JpAgent *b) {
  Batch x, y;
  PairLock env = {0, 0, 0, 0, 0};
  for (int s = 0; s < CHOICES * CHOICES; s++) {
    env.code = s / CHOICES;
    env.blocked = s % CHOICES;
    for (int e = 0; e < NUM_ENVS; e++)
      env_observe(&env, &x.obs[e * OBS_DIM], &x.masks[e * MASK_LEN]);
    y = x;
    check(jp_agent_act_greedy(a, NUM_ENVS, x.obs, NUM_ENVS * OBS_DIM, x.masks, sizeof x.masks, x.actions,
                              NUM_ENVS * N_SUB, NULL, 0, NULL, 0),
          "jp_agent_act_greedy");
    check(jp_agent_act_greedy(b, NUM_ENVS, y.obs, NUM_ENVS * OBS_DIM, y.masks, sizeof y.masks, y.actions,
                              NUM_ENVS * N_SUB, NULL, 0, NULL, 0),
          "jp_agent_act_greedy");
    if (memcmp(x.actions, y.actions, sizeof x.actions) != 0) return 0;
  }
  return 1;
}

int main(int argc, char **argv) {
  int quick = argc > 1 && strcmp(argv[1], "--quick") == 0;
  const char *path = argc > 1 + quick ? argv[1 + quick] : "train_c_env.safetensors";
  long total_steps = quick ? 2L * NUM_ENVS * NUM_STEPS : 16384L;

  char config[sizeof CONFIG + 32];
  snprintf(config, sizeof config, CONFIG, total_steps);
  JpAgent *agent = NULL;
  check(jp_agent_new(config, &agent), "jp_agent_new");
  JpAgentInfo info;
  check(jp_agent_info(agent, &info), "jp_agent_info");
  if (info.num_envs != NUM_ENVS || info.obs_dim != OBS_DIM || info.n_sub != N_SUB ||
      info.mask_len != MASK_LEN || !info.discrete) {
    fprintf(stderr, "train_c_env: unexpected agent shapes\n");
    return 1;
  }

  train(agent, total_steps);
  JpAgentStats stats;
  check(jp_agent_stats(agent, &stats), "jp_agent_stats");
  printf("trained %llu steps in %llu updates (%llu episodes, last mean return %.2f);\n"
         "last update: policy loss %.4f, approx-kl %.4f, unclipped samples %.2f "
         "(compound %.2f, sub-action %.2f, mix-ratio %.2f, mix-loss %.2f)\n",
         (unsigned long long)stats.global_step, (unsigned long long)stats.updates,
         (unsigned long long)stats.episodes, stats.episodic_return_mean,
         stats.last_update.policy_loss, stats.last_update.approx_kl,
         stats.last_update.unclipped_sample_frac,
         stats.last_update.unclipped_sample_frac_by_kind[JP_LOSS_COMPOUND],
         stats.last_update.unclipped_sample_frac_by_kind[JP_LOSS_SUB_ACTION],
         stats.last_update.unclipped_sample_frac_by_kind[JP_LOSS_MIX_RATIO],
         stats.last_update.unclipped_sample_frac_by_kind[JP_LOSS_MIX_LOSS]);
  if (stats.updates < 2) {
    fprintf(stderr, "train_c_env: expected at least two updates\n");
    return 1;
  }

  check(jp_agent_save(agent, path), "jp_agent_save");
  JpAgent *loaded = NULL;
  check(jp_agent_load(path, &loaded), "jp_agent_load");
  remove(path);
  int same = same_greedy_policy(agent, loaded);
  check(jp_agent_free(agent), "jp_agent_free");
  if (!same) {
    fprintf(stderr, "train_c_env: the reloaded agent acts differently\n");
    return 1;
  }

  int eval_steps = quick ? 8 : 200;
  double trained_rate = hit_rate(loaded, eval_steps), random_rate = hit_rate(NULL, eval_steps);
  check(jp_agent_free(loaded), "jp_agent_free");
  printf("hit rate after reload: %.3f (random policy %.3f, threshold %.2f)\n", trained_rate,
         random_rate, THRESHOLD);
  if (quick) {
    printf("train_c_env: quick run done (threshold not checked)\n");
    return 0;
  }
  if (trained_rate < THRESHOLD || random_rate >= THRESHOLD) {
    fprintf(stderr, "train_c_env: the trained agent did not pass the threshold\n");
    return 1;
  }
  printf("train_c_env: passed\n");
  return 0;
}
