/*
 * jointppo.hpp: header-only C++17 classes over the C API of jointppo.h.
 *
 * - Errors are exceptions: every failing call throws jointppo::Error, carrying the JP_ERR_*
 *   code and the library's message.
 * - jointppo::Agent owns a JpAgent* (RAII, move-only); the handle is freed by the destructor.
 * - Arrays are passed as jointppo::Span<T>, a pointer and a size (C++17 has no std::span),
 *   made implicitly from a std::vector, a std::array or a C array, or explicitly from a
 *   pointer and a size. Flags (masks, terminated, truncated, active) are uint8_t 0/1, because
 *   std::vector<bool> has no contiguous storage.
 *
 * Thread safety is that of the C functions (see jointppo.h): an Agent may be used from several
 * threads, its calls are serialised; policy_loss is reentrant.
 */
#ifndef JOINTPPO_HPP
#define JOINTPPO_HPP

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "jointppo.h"

namespace jointppo {

/// A failed call: `code()` is its JP_ERR_* code, `what()` the library's message.
class Error : public std::runtime_error {
 public:
  Error(int32_t code, const std::string &message) : std::runtime_error(message), code_(code) {}
  int32_t code() const noexcept { return code_; }

 private:
  int32_t code_;
};

namespace detail {
/// Throws the calling thread's last error when `rc` is not JP_OK.
inline void check(int32_t rc) {
  if (rc != JP_OK) throw Error(rc, jp_last_error());
}

/// Throws JP_ERR_INVALID_ARGUMENT unless `size == expected`: for the sizes the C functions
/// take as one shared count, which the spans could contradict.
inline void check_size(const char *where, const char *name, std::size_t size,
                       std::size_t expected) {
  if (size != expected)
    throw Error(JP_ERR_INVALID_ARGUMENT, std::string(where) + ": `" + name + "` has " +
                                             std::to_string(size) + " elements, expected " +
                                             std::to_string(expected));
}
}  // namespace detail

/// A non-owning view of `size()` contiguous `T`s; an empty one passes NULL to C.
template <class T>
class Span {
 public:
  constexpr Span() noexcept = default;
  constexpr Span(T *data, std::size_t size) noexcept : data_(size ? data : nullptr), size_(size) {}
  /// From any contiguous container with `data()` and `size()` (std::vector, std::array, ...).
  template <class C, class = std::enable_if_t<std::is_convertible_v<
                         std::remove_pointer_t<decltype(std::declval<C &>().data())> (*)[],
                         T (*)[]>>>
  constexpr Span(C &&c) noexcept : Span(c.data(), c.size()) {}
  template <std::size_t N>
  constexpr Span(T (&a)[N]) noexcept : Span(a, N) {}

  constexpr T *data() const noexcept { return data_; }
  constexpr std::size_t size() const noexcept { return size_; }
  constexpr bool empty() const noexcept { return size_ == 0; }

 private:
  T *data_ = nullptr;
  std::size_t size_ = 0;
};

/// JP_LOSS_* as a C++ enum.
enum class LossKind : int32_t {
  Compound = JP_LOSS_COMPOUND,
  SubAction = JP_LOSS_SUB_ACTION,
  MixRatio = JP_LOSS_MIX_RATIO,
  MixLoss = JP_LOSS_MIX_LOSS,
};

/// A JpLossConfig with the usual defaults: w 0.5, eps 0.2, no dual clip, mean reduction.
inline JpLossConfig loss_config(LossKind kind, float w = 0.5f, float clip_eps = 0.2f,
                                float dual_clip = 0.0f, bool reduce_sum = false) {
  return JpLossConfig{static_cast<int32_t>(kind), w, clip_eps, dual_clip, reduce_sum ? 1 : 0};
}

/// The loss to minimise and its clipping statistics.
struct LossResult {
  float loss;
  JpLossStats stats;
};

/// jp_policy_loss on `adv.size()` samples of `n_sub` sub-actions; writes the gradient with
/// respect to `new_logp` into `grad_new_logp` unless it is empty, and treats an empty `active`
/// as all active.
inline LossResult policy_loss(const JpLossConfig &cfg, std::size_t n_sub,
                              Span<const float> new_logp, Span<const float> old_logp,
                              Span<const float> adv, Span<const uint8_t> active = {},
                              Span<float> grad_new_logp = {}) {
  const char *where = "jointppo::policy_loss";
  const std::size_t n = adv.size() * n_sub;
  detail::check_size(where, "new_logp", new_logp.size(), n);
  detail::check_size(where, "old_logp", old_logp.size(), n);
  if (!active.empty()) detail::check_size(where, "active", active.size(), n);
  if (!grad_new_logp.empty()) detail::check_size(where, "grad_new_logp", grad_new_logp.size(), n);
  LossResult r{};
  detail::check(jp_policy_loss(&cfg, adv.size(), n_sub, new_logp.data(), old_logp.data(),
                               adv.data(), active.data(), &r.loss, grad_new_logp.data(),
                               &r.stats));
  return r;
}

/// A PPO agent (see jp_agent_new), freed when this object is destroyed.
class Agent {
 public:
  /// What one act returns, sized for the agent.
  struct Step {
    std::vector<float> actions;  ///< num_envs * n_sub
    std::vector<float> logp;     ///< num_envs * n_sub
    std::vector<float> values;   ///< num_envs
  };

  /// An agent from a TOML configuration (the CLI's format).
  static Agent from_config(const std::string &toml) {
    JpAgent *h = nullptr;
    detail::check(jp_agent_new(toml.c_str(), &h));
    return Agent(h);
  }

  /// An agent saved by save().
  static Agent load(const std::string &path) {
    JpAgent *h = nullptr;
    detail::check(jp_agent_load(path.c_str(), &h));
    return Agent(h);
  }

  Agent(Agent &&other) noexcept : handle_(std::exchange(other.handle_, nullptr)), info_(other.info_) {}
  Agent &operator=(Agent &&other) noexcept {
    if (this != &other) {
      jp_agent_free(handle_);
      handle_ = std::exchange(other.handle_, nullptr);
      info_ = other.info_;
    }
    return *this;
  }
  Agent(const Agent &) = delete;
  Agent &operator=(const Agent &) = delete;
  ~Agent() { jp_agent_free(handle_); }

  /// The shapes of the agent's arrays.
  const JpAgentInfo &info() const noexcept { return info_; }
  /// The C handle, still owned by this object.
  JpAgent *get() const noexcept { return handle_; }

  /// Samples actions for `rows` observations (jp_agent_act) into caller arrays; `logp` and
  /// `values` may be empty. A training agent takes `num_envs` rows and records the step.
  void act_into(std::size_t rows, Span<const float> obs, Span<const uint8_t> masks,
                Span<float> actions, Span<float> logp = {}, Span<float> values = {}) {
    detail::check(jp_agent_act(handle_, rows, obs.data(), obs.size(), masks.data(), masks.size(),
                               actions.data(), actions.size(), logp.data(), logp.size(),
                               values.data(), values.size()));
  }

  /// Samples actions (jp_agent_act) for `obs.size() / obs_dim` rows; `masks` may be empty for
  /// continuous actions.
  Step act(Span<const float> obs, Span<const uint8_t> masks = {}) {
    const std::size_t rows = rows_of(obs);
    Step s = empty_step(rows);
    act_into(rows, obs, masks, s.actions, s.logp, s.values);
    return s;
  }

  /// The most likely actions for any number of rows, recording nothing (jp_agent_act_greedy).
  Step act_greedy(Span<const float> obs, Span<const uint8_t> masks = {}) {
    const std::size_t rows = rows_of(obs);
    Step s = empty_step(rows);
    detail::check(jp_agent_act_greedy(handle_, rows, obs.data(), obs.size(), masks.data(),
                                      masks.size(), s.actions.data(), s.actions.size(),
                                      s.logp.data(), s.logp.size(), s.values.data(),
                                      s.values.size()));
    return s;
  }

  /// Reports the last act's outcome and the observations after it (jp_agent_observe);
  /// `final_obs` may be empty. Returns whether it ran a PPO update (at a rollout's end).
  bool observe(Span<const float> rewards, Span<const uint8_t> terminated,
               Span<const uint8_t> truncated, Span<const float> next_obs,
               Span<const float> final_obs = {}) {
    const char *where = "jointppo::Agent::observe";
    detail::check_size(where, "terminated", terminated.size(), rewards.size());
    detail::check_size(where, "truncated", truncated.size(), rewards.size());
    int32_t updated = 0;
    detail::check(jp_agent_observe(handle_, rewards.data(), terminated.data(), truncated.data(),
                                   rewards.size(), next_obs.data(), next_obs.size(),
                                   final_obs.data(), final_obs.size(), &updated));
    return updated != 0;
  }

  void set_training(bool training) { detail::check(jp_agent_set_training(handle_, training)); }

  void save(const std::string &path) const { detail::check(jp_agent_save(handle_, path.c_str())); }

  JpAgentStats stats() const {
    JpAgentStats s{};
    detail::check(jp_agent_stats(handle_, &s));
    return s;
  }

 private:
  explicit Agent(JpAgent *handle) : handle_(handle) {
    int32_t rc = jp_agent_info(handle_, &info_);
    if (rc != JP_OK) {
      Error e(rc, jp_last_error());
      jp_agent_free(handle_);
      throw e;
    }
  }

  /// Whole rows of `obs`; a partial row is left for the library to refuse (as num_envs rows).
  std::size_t rows_of(Span<const float> obs) const noexcept {
    const std::size_t d = info_.obs_dim;
    return d > 0 && obs.size() > 0 && obs.size() % d == 0 ? obs.size() / d : info_.num_envs;
  }

  Step empty_step(std::size_t rows) const {
    const std::size_t per_sub = rows * info_.n_sub;
    return Step{std::vector<float>(per_sub), std::vector<float>(per_sub),
                std::vector<float>(rows)};
  }

  JpAgent *handle_ = nullptr;
  JpAgentInfo info_{};
};

}  // namespace jointppo

#endif /* JOINTPPO_HPP */
