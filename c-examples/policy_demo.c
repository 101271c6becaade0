/*
 * policy_demo: acting with a trained policy from C, through the play-only functions
 * (jp_policy_*), which libjointppo_policy.so exports without libtorch and libjointppo.so too.
 * It includes only their header, jointppo_policy.h, so it builds against either library.
 *
 *   policy_demo CHECKPOINT [POLICY_FILE [GRIDNET_MODEL]]
 *
 * It loads the checkpoint (the committed microRTS model) and, if given, the policy file
 * `jointppo export` wrote from it (and a gridnet model, which it plays on a 16x16 map with
 * jp_policy_for_map); acts greedily and sampled on a few rows of microRTS-like
 * observations and masks; checks that both files give the same greedy actions, that every
 * row alone acts as in the batch, that sampled actions are legal and a seed repeats them.
 * Then it walks the error paths (NULL pointers, wrong lengths, rows 0, a mask byte other than
 * 0 or 1, NaN observations, temperatures outside [1e-4, 1e4], a freed handle, missing and
 * foreign files): each returns its code and a message and writes nothing. Exit status 0 when
 * all checks pass.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "jointppo_policy.h"

#define ROWS 4

#include "check.h"

/* A call that must fail with `code`, name `needle` in its message and leave `out` alone. */
#define EXPECT_ERR(call, code, needle)                                                       \
  do {                                                                                       \
    int rc_ = (call);                                                                        \
    CHECK(rc_ == (code), "%s returned %d, expected %d (%s)", #call, rc_, (code),             \
          jp_last_error());                                                                  \
    CHECK(strstr(jp_last_error(), (needle)) != NULL, "%s: message '%s' lacks '%s'", #call, \
          jp_last_error(), (needle));                                                        \
  } while (0)

static unsigned long long rng_state = 88172645463325252ULL;
static double uniform(void) {
  rng_state ^= rng_state << 13;
  rng_state ^= rng_state >> 7;
  rng_state ^= rng_state << 17;
  return (double)(rng_state >> 11) / 9007199254740992.0;
}

/* microRTS-like rows: sparse 0/1 planes; masks with three free units, each with NOOP legal. */
static void fill(const JpPolicyInfo *info, size_t cells, float *obs, uint8_t *masks) {
  for (size_t i = 0; i < ROWS * info->obs_dim; i++) obs[i] = uniform() < 0.1 ? 1.0f : 0.0f;
  memset(masks, 0, ROWS * info->mask_len);
  size_t unit = (info->mask_len - cells) / cells;
  for (size_t r = 0; r < ROWS; r++) {
    uint8_t *m = masks + r * info->mask_len;
    for (int u = 0; u < 3; u++) {
      size_t cell = (size_t)(uniform() * cells);
      m[cell] = 1;
      uint8_t *um = m + cells + cell * unit;
      um[0] = 1;
      for (size_t j = 1; j < unit; j++) um[j] = uniform() < 0.3;
    }
  }
}

static JpPolicy *load(const char *path) {
  JpPolicy *p = NULL;
  int rc = jp_policy_load(path, &p);
  CHECK(rc == JP_OK && p != NULL, "jp_policy_load(%s): %d %s", path, rc, jp_last_error());
  return p;
}

static void errors(JpPolicy *p, const JpPolicyInfo *info, const float *obs, const uint8_t *masks) {
  size_t n_obs = ROWS * info->obs_dim, n_masks = ROWS * info->mask_len, n_act = ROWS * info->n_sub;
  float *actions = malloc(n_act * sizeof(float));
  for (size_t i = 0; i < n_act; i++) actions[i] = -7.0f;

  EXPECT_ERR(jp_policy_act_greedy(NULL, ROWS, obs, n_obs, masks, n_masks, actions, n_act),
             JP_ERR_NULL_POINTER, "policy");
  EXPECT_ERR(jp_policy_act_greedy(p, ROWS, NULL, n_obs, masks, n_masks, actions, n_act),
             JP_ERR_NULL_POINTER, "obs");
  EXPECT_ERR(jp_policy_act(p, ROWS, obs, n_obs, masks, n_masks, NULL, n_act), JP_ERR_NULL_POINTER,
             "actions");
  EXPECT_ERR(jp_policy_act(p, 0, obs, n_obs, masks, n_masks, actions, n_act), JP_ERR_ZERO_SIZE,
             "rows");
  EXPECT_ERR(jp_policy_act(p, ROWS, obs, n_obs - 1, masks, n_masks, actions, n_act),
             JP_ERR_INVALID_ARGUMENT, "obs_len");
  EXPECT_ERR(jp_policy_act(p, ROWS, obs, n_obs, masks, n_masks - 1, actions, n_act),
             JP_ERR_INVALID_ARGUMENT, "masks_len");
  EXPECT_ERR(jp_policy_act_greedy(p, ROWS, obs, n_obs, masks, n_masks, actions, n_act - 1),
             JP_ERR_INVALID_ARGUMENT, "actions_len");
  EXPECT_ERR(jp_policy_act(p, (size_t)-1, obs, n_obs, masks, n_masks, actions, n_act),
             JP_ERR_SIZE_OVERFLOW, "rows");
  EXPECT_ERR(jp_policy_act_greedy(p, ROWS, obs, n_obs, masks, n_masks, (float *)obs, n_act),
             JP_ERR_INVALID_ARGUMENT, "overlaps");

  float *bad_obs = malloc(n_obs * sizeof(float));
  memcpy(bad_obs, obs, n_obs * sizeof(float));
  bad_obs[3] = NAN;
  EXPECT_ERR(jp_policy_act_greedy(p, ROWS, bad_obs, n_obs, masks, n_masks, actions, n_act),
             JP_ERR_NON_FINITE, "finite");
  uint8_t *bad_masks = malloc(n_masks);
  memcpy(bad_masks, masks, n_masks);
  bad_masks[1] = 2;
  EXPECT_ERR(jp_policy_act(p, ROWS, obs, n_obs, bad_masks, n_masks, actions, n_act),
             JP_ERR_INVALID_ARGUMENT, "0 or 1");
  for (size_t i = 0; i < n_act; i++) CHECK(actions[i] == -7.0f, "actions[%zu] written on failure", i);
  /* Row 1: no unit can act. Its heads take no part (0), as in the agent. */
  memset(bad_masks + info->mask_len, 0, info->mask_len);
  bad_masks[1] = masks[1];
  CHECK(jp_policy_act(p, ROWS, obs, n_obs, bad_masks, n_masks, actions, n_act) == JP_OK,
        "a row with no legal choice: %s", jp_last_error());
  for (size_t i = info->n_sub; i < 2 * info->n_sub; i++) CHECK(actions[i] == 0.0f, "row 1 takes no part");
  for (size_t i = 0; i < n_act; i++) actions[i] = -7.0f;
  free(bad_obs);
  free(bad_masks);

  JpPolicyInfo untouched = {0};
  EXPECT_ERR(jp_policy_info(p, NULL), JP_ERR_NULL_POINTER, "info_out");
  EXPECT_ERR(jp_policy_info((const JpPolicy *)(uintptr_t)0xdead, &untouched),
             JP_ERR_INVALID_HANDLE, "not live");
  CHECK(untouched.obs_dim == 0, "info written on failure");

  JpPolicy *q = (JpPolicy *)(uintptr_t)0x1;
  /* The committed model is an MLP: its weights are for its own map size only. */
  EXPECT_ERR(jp_policy_for_map(p, 16, 16, &q), JP_ERR_INVALID_ARGUMENT, "only a gridnet");
  EXPECT_ERR(jp_policy_for_map(p, 16, 16, NULL), JP_ERR_NULL_POINTER, "policy_out");
  EXPECT_ERR(jp_policy_for_map((const JpPolicy *)(uintptr_t)0xdead, 8, 8, &q), JP_ERR_INVALID_HANDLE,
             "not live");
  EXPECT_ERR(jp_policy_load("/nonexistent/policy.safetensors", &q), JP_ERR_IO, "nonexistent");
  EXPECT_ERR(jp_policy_load("/proc/self/status", &q), JP_ERR_CHECKPOINT, "safetensors");
  EXPECT_ERR(jp_policy_load(NULL, &q), JP_ERR_NULL_POINTER, "path");
  EXPECT_ERR(jp_policy_load("x", NULL), JP_ERR_NULL_POINTER, "policy_out");
  CHECK(q == (JpPolicy *)(uintptr_t)0x1, "policy_out written on failure");
  free(actions);
}

/* A gridnet model (trained on 10x10) on a 16x16 map: the new policy's shapes are the map's,
   its greedy cells legal there; the model itself is unchanged. */
static void other_map(const char *path) {
  JpPolicy *g = load(path), *big = NULL;
  if (g == NULL) return;
  JpPolicyInfo own, info;
  CHECK(jp_policy_info(g, &own) == JP_OK && own.obs_dim == 2700, "gridnet info: %s", jp_last_error());
  CHECK(jp_policy_for_map(g, 16, 16, &big) == JP_OK && big != NULL, "for_map: %s", jp_last_error());
  if (big == NULL) return;
  CHECK(jp_policy_info(big, &info) == JP_OK, "16x16 info: %s", jp_last_error());
  CHECK(info.obs_dim == 27 * 256 && info.n_sub == 8 && info.mask_len == 256 * 79,
        "16x16 info %zu %zu %zu", info.obs_dim, info.n_sub, info.mask_len);
  size_t n_obs = ROWS * info.obs_dim, n_masks = ROWS * info.mask_len, n_act = ROWS * info.n_sub;
  float *obs = malloc(n_obs * sizeof(float)), *actions = malloc(n_act * sizeof(float));
  uint8_t *masks = malloc(n_masks);
  fill(&info, 256, obs, masks);
  CHECK(jp_policy_act_greedy(big, ROWS, obs, n_obs, masks, n_masks, actions, n_act) == JP_OK,
        "16x16 act_greedy: %s", jp_last_error());
  for (size_t r = 0; r < ROWS; r++) {
    CHECK(masks[r * info.mask_len + (size_t)actions[r * info.n_sub]], "16x16 cell of row %zu", r);
  }
  /* The 10x10 policy refuses the 16x16 rows. */
  EXPECT_ERR(jp_policy_act_greedy(g, ROWS, obs, n_obs, masks, n_masks, actions, n_act),
             JP_ERR_INVALID_ARGUMENT, "obs");
  EXPECT_ERR(jp_policy_for_map(g, 0, 16, &big), JP_ERR_INVALID_ARGUMENT, "0x16");
  CHECK(jp_policy_free(big) == JP_OK && jp_policy_free(g) == JP_OK, "free gridnets");
  free(obs);
  free(actions);
  free(masks);
}

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s CHECKPOINT [POLICY_FILE [GRIDNET_MODEL]]\n", argv[0]);
    return 2;
  }
  CHECK(jp_abi_version() == JP_ABI_VERSION, "ABI %u, header %u", jp_abi_version(), JP_ABI_VERSION);
  JpPolicy *p = load(argv[1]);
  if (p == NULL) return 1;
  JpPolicyInfo info;
  CHECK(jp_policy_info(p, &info) == JP_OK, "info: %s", jp_last_error());
  CHECK(info.obs_dim == 2700 && info.n_sub == 8 && info.mask_len == 7900 && info.discrete == 1,
        "info %zu %zu %zu %d", info.obs_dim, info.n_sub, info.mask_len, info.discrete);
  size_t n_obs = ROWS * info.obs_dim, n_masks = ROWS * info.mask_len, n_act = ROWS * info.n_sub;
  float *obs = malloc(n_obs * sizeof(float));
  uint8_t *masks = malloc(n_masks);
  float *greedy = malloc(n_act * sizeof(float));
  float *other = malloc(n_act * sizeof(float));
  fill(&info, 100, obs, masks);

  CHECK(jp_policy_act_greedy(p, ROWS, obs, n_obs, masks, n_masks, greedy, n_act) == JP_OK,
        "act_greedy: %s", jp_last_error());
  for (size_t r = 0; r < ROWS; r++) {
    float one[8];
    CHECK(jp_policy_act_greedy(p, 1, obs + r * info.obs_dim, info.obs_dim,
                               masks + r * info.mask_len, info.mask_len, one, info.n_sub) == JP_OK,
          "one row: %s", jp_last_error());
    CHECK(memcmp(one, greedy + r * info.n_sub, sizeof one) == 0, "row %zu alone differs", r);
    CHECK(masks[r * info.mask_len + (size_t)greedy[r * info.n_sub]], "greedy cell of row %zu", r);
  }
  CHECK(jp_policy_seed(p, 11) == JP_OK, "seed");
  CHECK(jp_policy_act(p, ROWS, obs, n_obs, masks, n_masks, other, n_act) == JP_OK, "act: %s",
        jp_last_error());
  for (size_t r = 0; r < ROWS; r++) {
    CHECK(masks[r * info.mask_len + (size_t)other[r * info.n_sub]], "sampled cell of row %zu", r);
  }
  float *again = malloc(n_act * sizeof(float));
  jp_policy_seed(p, 11);
  CHECK(jp_policy_act(p, ROWS, obs, n_obs, masks, n_masks, again, n_act) == JP_OK, "act again");
  CHECK(memcmp(other, again, n_act * sizeof(float)) == 0, "the same seed samples the same");
  // A vanishing temperature samples the greedy actions; a meaningless one is refused.
  CHECK(jp_policy_set_temperature(p, 1e-4f) == JP_OK, "temperature: %s", jp_last_error());
  CHECK(jp_policy_act(p, ROWS, obs, n_obs, masks, n_masks, again, n_act) == JP_OK, "act cold");
  CHECK(memcmp(greedy, again, n_act * sizeof(float)) == 0, "near 0 the samples are greedy");
  EXPECT_ERR(jp_policy_set_temperature(p, 0.0f), JP_ERR_INVALID_ARGUMENT, "temperature");
  EXPECT_ERR(jp_policy_set_temperature(p, -2.0f), JP_ERR_INVALID_ARGUMENT, "between");
  EXPECT_ERR(jp_policy_set_temperature(p, 1.4e-45f), JP_ERR_INVALID_ARGUMENT, "between");
  EXPECT_ERR(jp_policy_set_temperature(p, FLT_MAX), JP_ERR_INVALID_ARGUMENT, "between");
  CHECK(jp_policy_set_temperature(p, 1.0f) == JP_OK, "temperature 1");
  free(again);

  if (argc > 2) {
    JpPolicy *exported = load(argv[2]);
    if (exported != NULL) {
      CHECK(jp_policy_act_greedy(exported, ROWS, obs, n_obs, masks, n_masks, other, n_act) == JP_OK,
            "exported act_greedy: %s", jp_last_error());
      CHECK(memcmp(other, greedy, n_act * sizeof(float)) == 0,
            "the export acts as the checkpoint");
      CHECK(jp_policy_free(exported) == JP_OK, "free exported");
    }
  }

  if (argc > 3) other_map(argv[3]);

  errors(p, &info, obs, masks);
  CHECK(jp_policy_free(p) == JP_OK, "free");
  EXPECT_ERR(jp_policy_free(p), JP_ERR_INVALID_HANDLE, "not live");
  EXPECT_ERR(jp_policy_act_greedy(p, ROWS, obs, n_obs, masks, n_masks, greedy, n_act),
             JP_ERR_INVALID_HANDLE, "not live");
  CHECK(jp_policy_free(NULL) == JP_OK, "free(NULL)");
  int cell = (int)greedy[0], type = (int)greedy[1];
  free(obs);
  free(masks);
  free(greedy);
  free(other);
  if (failures) {
    fprintf(stderr, "%d checks failed\n", failures);
    return 1;
  }
  printf("policy_demo: all checks passed (greedy row 0: cell %d, type %d)\n", cell, type);
  return 0;
}
