// cpp_demo: jointppo from C++ through include/jointppo.hpp.
//
// 1. The loss kernel on std::vectors, checked where the answer is known in closed form.
// 2. Errors as exceptions carrying the code and the message.
// 3. An agent (RAII) trained on "coupled reach", a small continuous task written here: the
//    observation is a target t in [-1, 1]^2, the action a in R^2 has the effect
//    (a0, a1 + 0.5 a0), and the reward is exp(-|effect - t|^2). Its greedy reward must rise
//    well above that of the untrained agent, and survive a save and a load.
//
// Usage: cpp_demo [--quick]   (--quick: a short training run, no improvement check)

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "jointppo.hpp"

namespace {

int failures = 0;

void expect(bool ok, const std::string &what) {
  if (!ok) {
    ++failures;
    std::fprintf(stderr, "FAIL: %s\n", what.c_str());
  }
}

void loss_kernel() {
  // With new == old every ratio is 1: nothing is clipped, the compound loss is -mean(A) and
  // its gradient -A[b] / batch for every sub-action.
  const std::size_t batch = 3, n_sub = 2;
  std::vector<float> logp{-0.5f, -1.0f, -0.2f, -2.0f, -0.7f, -0.3f};
  std::vector<float> adv{1.0f, -2.0f, 0.5f};
  std::vector<float> grad(batch * n_sub);
  auto r = jointppo::policy_loss(jointppo::loss_config(jointppo::LossKind::Compound), n_sub,
                                 logp, logp, adv, {}, grad);
  expect(std::fabs(r.loss - 0.5f / 3.0f) < 1e-6f, "compound loss is -mean(A)");
  for (std::size_t j = 0; j < grad.size(); ++j)
    expect(std::fabs(grad[j] + adv[j / n_sub] / batch) < 1e-6f, "compound gradient");
  expect(r.stats.unclipped_sample_frac == 1.0f && r.stats.approx_kl == 0.0f, "no clipping");
  std::printf("policy_loss (compound, ratio 1): %.6f\n", r.loss);
}

void errors_are_exceptions() {
  try {
    jointppo::Agent::from_config("total_timesteps = 8\nnum_envs = 1\nnum_steps = 8\n"
                                 "obs_dim = 2\n[action]\nkind = \"continuous\"\ndim = 1\n"
                                 "[ppo]\ngamma = 2.0\n");
    expect(false, "a bad config throws");
  } catch (const jointppo::Error &e) {
    expect(e.code() == JP_ERR_INVALID_CONFIG, "a bad config is JP_ERR_INVALID_CONFIG");
    expect(std::strstr(e.what(), "ppo.gamma") != nullptr, "the message names the key");
    std::printf("bad config -> code %d: %s\n", e.code(), e.what());
  }
  std::vector<float> three(3);
  try {
    jointppo::policy_loss(jointppo::loss_config(jointppo::LossKind::SubAction), 2, three,
                          three, three);
    expect(false, "arrays of the wrong size throw");
  } catch (const jointppo::Error &e) {
    expect(e.code() == JP_ERR_INVALID_ARGUMENT, "a wrong size is JP_ERR_INVALID_ARGUMENT");
  }
  try {
    jointppo::policy_loss(jointppo::loss_config(jointppo::LossKind::MixLoss, 1.5f), 1, three,
                          three, three);
    expect(false, "w = 1.5 throws");
  } catch (const jointppo::Error &e) {
    expect(e.code() == JP_ERR_INVALID_CONFIG, "w = 1.5 is JP_ERR_INVALID_CONFIG");
  }
}

constexpr std::size_t kEnvs = 4, kDim = 2, kEpisode = 10;

struct CoupledReach {
  std::mt19937 rng;
  std::vector<float> target = std::vector<float>(kEnvs * kDim);
  std::size_t t = 0;

  explicit CoupledReach(unsigned seed) : rng(seed) { reset(); }
  void reset() {
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (float &x : target) x = u(rng);
    t = 0;
  }
  // Rewards of `actions` ([kEnvs][kDim]); all environments end their episodes together.
  std::vector<float> step(const std::vector<float> &actions) {
    std::vector<float> rewards(kEnvs);
    for (std::size_t e = 0; e < kEnvs; ++e) {
      const float *a = &actions[e * kDim], *g = &target[e * kDim];
      float d0 = a[0] - g[0], d1 = a[1] + 0.5f * a[0] - g[1];
      rewards[e] = std::exp(-(d0 * d0 + d1 * d1));
    }
    ++t;
    return rewards;
  }
};

float greedy_reward(jointppo::Agent &agent) {
  CoupledReach env(77);
  float total = 0.0f;
  for (int i = 0; i < 50; ++i) {
    env.reset();
    for (float r : env.step(agent.act_greedy(env.target).actions)) total += r;
  }
  return total / (50.0f * kEnvs);
}

void train_agent(bool quick) {
  const long total = quick ? 2 * 64 * kEnvs : 24576;
  std::string config = "seed = 5\ntotal_timesteps = " + std::to_string(total) +
                       "\nnum_envs = 4\nnum_steps = 64\nobs_dim = 2\n"
                       "[action]\nkind = \"continuous\"\ndim = 2\n"
                       "[loss]\nkind = \"mix-loss\"\nw = 0.5\n"
                       "[ppo]\nlearning_rate = 0.003\nnum_minibatches = 4\nupdate_epochs = 4\n"
                       "gamma = 0.9\n"
                       "[network]\nkind = \"mlp\"\nhidden = [32, 32]\n";
  jointppo::Agent agent = jointppo::Agent::from_config(config);
  const float before = greedy_reward(agent);

  CoupledReach env(1);
  std::vector<uint8_t> terminated(kEnvs, 0), truncated(kEnvs, 0);
  for (long step = 0; step < total / static_cast<long>(kEnvs); ++step) {
    std::vector<float> rewards = env.step(agent.act(env.target).actions);
    const bool ended = env.t == kEpisode;
    std::fill(truncated.begin(), truncated.end(), ended);
    if (ended) {
      std::vector<float> final_obs = env.target;  // the next target is as good as any
      env.reset();
      agent.observe(rewards, terminated, truncated, env.target, final_obs);
    } else {
      agent.observe(rewards, terminated, truncated, env.target);
    }
  }
  const JpAgentStats stats = agent.stats();

  const std::string path = "cpp_demo.safetensors";
  agent.save(path);
  jointppo::Agent loaded = jointppo::Agent::load(path);
  std::remove(path.c_str());
  jointppo::Agent moved = std::move(loaded);  // ownership moves; `loaded` frees nothing
  expect(loaded.get() == nullptr && moved.get() != nullptr, "moving transfers the handle");
  const float after = greedy_reward(moved);
  expect(after == greedy_reward(agent), "the loaded agent acts as the saved one");
  std::printf("coupled reach: %llu updates, greedy reward %.3f before training, %.3f after\n",
              static_cast<unsigned long long>(stats.updates), before, after);
  expect(stats.updates >= 2, "training ran");
  if (!quick) expect(after > before + 0.2f && after > 0.8f, "training improved the policy");
}

}  // namespace

int main(int argc, char **argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  try {
    loss_kernel();
    errors_are_exceptions();
    train_agent(quick);
  } catch (const jointppo::Error &e) {
    std::fprintf(stderr, "cpp_demo: unexpected error %d: %s\n", e.code(), e.what());
    return 1;
  }
  if (failures) {
    std::fprintf(stderr, "cpp_demo: %d check(s) failed\n", failures);
    return 1;
  }
  std::printf("cpp_demo: all checks passed\n");
  return 0;
}
