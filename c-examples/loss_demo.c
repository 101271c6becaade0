/*
 * loss_demo: the joint-action loss from C, for a caller with its own networks and autograd.
 *
 * It evaluates jp_policy_loss on a small batch under all four kinds (with and without dual
 * clip, mean and sum reduction) and checks the loss against the formula of DESIGN.md section 1
 * computed here, the gradient against central differences of that formula, and the approx-KL
 * and clip fractions against their definitions. Then it walks every error path: each returns
 * its code and a message, and leaves the outputs untouched. Exit status 0 when all checks pass.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "jointppo.h"

#define BATCH 4
#define N_SUB 3
#define N (BATCH * N_SUB)

#include "check.h"

/* The inputs: old and new log-probabilities whose ratios fall inside and outside the clip
 * range, advantages of both signs, one inactive sub-action. */
static const float OLD_LOGP[N] = {-1.1f, -0.7f, -2.0f, -0.9f, -1.5f, -0.9f,
                                  -0.6f, -1.2f, -0.8f, -1.9f, -0.4f, -1.0f};
static const float NEW_LOGP[N] = {-0.8f, -0.75f, -1.5f, -0.5f, -1.45f, -0.7f,
                                  -0.62f, -0.85f, -0.77f, -2.3f, -0.41f, -0.55f};
static const float ADV[BATCH] = {1.0f, -0.5f, 0.8f, -1.2f};
static const uint8_t ACTIVE[N] = {1, 1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 1};

/* ---- the reference: the loss as DESIGN.md section 1 writes it, in double ---- */

static double clampd(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* s(r, A), with the dual clip c (0 = off) for A < 0 */
static double surrogate(double r, double a, double eps, double c) {
  double s = fmin(r * a, clampd(r, 1.0 - eps, 1.0 + eps) * a);
  if (c != 0.0 && a < 0.0) s = fmax(s, c * a);
  return s;
}

static double reference_loss(const JpLossConfig *cfg, const double *new_logp) {
  double eps = cfg->clip_eps, c = cfg->dual_clip, w = cfg->w;
  double compound = 0.0, sub = 0.0, mix_ratio = 0.0;
  for (int b = 0; b < BATCH; b++) {
    double d[N_SUB], sum_d = 0.0;
    int n_active = 0;
    for (int i = 0; i < N_SUB; i++) {
      int j = b * N_SUB + i;
      d[i] = ACTIVE[j] ? new_logp[j] - OLD_LOGP[j] : 0.0;
      sum_d += d[i];
      n_active += ACTIVE[j];
    }
    double r_joint = exp(sum_d), a = ADV[b];
    double scale = cfg->reduce_sum ? 1.0 : 1.0 / n_active;
    compound += surrogate(r_joint, a, eps, c);
    for (int i = 0; i < N_SUB; i++) {
      if (!ACTIVE[b * N_SUB + i]) continue;
      sub += scale * surrogate(exp(d[i]), a, eps, c);
      mix_ratio += scale * surrogate(w * r_joint + (1.0 - w) * exp(d[i]), a, eps, c);
    }
  }
  compound /= -BATCH;
  sub /= -BATCH;
  mix_ratio /= -BATCH;
  switch (cfg->kind) {
    case JP_LOSS_COMPOUND: return compound;
    case JP_LOSS_SUB_ACTION: return sub;
    case JP_LOSS_MIX_RATIO: return mix_ratio;
    default: return w * compound + (1.0 - w) * sub;
  }
}

/* d loss / d new_logp[j] by central differences of the reference. */
static double reference_grad(const JpLossConfig *cfg, int j) {
  double x[N];
  const double h = 1e-6;
  for (int k = 0; k < N; k++) x[k] = NEW_LOGP[k];
  x[j] = NEW_LOGP[j] + h;
  double up = reference_loss(cfg, x);
  x[j] = NEW_LOGP[j] - h;
  return (up - reference_loss(cfg, x)) / (2.0 * h);
}

/* Mean of (r - 1) - ln r over samples, r the compound ratio; and for the compound kind the
 * fraction of samples outside [1 - eps, 1 + eps] and the fraction whose gradient passes. */
static void reference_compound_stats(const JpLossConfig *cfg, double *kl, double *outside,
                                     double *passing) {
  *kl = *outside = *passing = 0.0;
  for (int b = 0; b < BATCH; b++) {
    double sum_d = 0.0, a = ADV[b];
    for (int i = 0; i < N_SUB; i++) {
      int j = b * N_SUB + i;
      if (ACTIVE[j]) sum_d += NEW_LOGP[j] - OLD_LOGP[j];
    }
    double r = exp(sum_d), eps = cfg->clip_eps;
    *kl += (r - 1.0) - sum_d;
    *outside += fabs(r - 1.0) > eps;
    int cut = (a > 0 && r >= 1.0 + eps) || (a < 0 && r <= 1.0 - eps) ||
              (cfg->dual_clip != 0.0f && a < 0 && r >= cfg->dual_clip);
    *passing += !cut;
  }
  *kl /= BATCH;
  *outside /= BATCH;
  *passing /= BATCH;
}

static void check_against_reference(void) {
  static const char *const KIND_NAMES[] = {"compound", "sub-action", "mix-ratio", "mix-loss"};
  const float dual_clips[] = {0.0f, 1.5f};
  for (int kind = JP_LOSS_COMPOUND; kind <= JP_LOSS_MIX_LOSS; kind++) {
    for (int variant = 0; variant < 4; variant++) {
      JpLossConfig cfg = {kind, 0.4f, 0.2f, dual_clips[variant % 2], variant / 2};
      float loss = 0.0f, grad[N];
      JpLossStats stats;
      int32_t rc = jp_policy_loss(&cfg, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, ADV, ACTIVE, &loss,
                                  grad, &stats);
      CHECK(rc == JP_OK, "%s: rc %d (%s)", KIND_NAMES[kind], rc, jp_last_error());
      CHECK(strcmp(jp_last_error(), "") == 0, "no message after a success");
      double x[N];
      for (int k = 0; k < N; k++) x[k] = NEW_LOGP[k];
      double expected = reference_loss(&cfg, x);
      CHECK(fabs(loss - expected) < 1e-6, "%s variant %d: loss %.8f, reference %.8f",
            KIND_NAMES[kind], variant, loss, expected);
      for (int j = 0; j < N; j++) {
        double g = reference_grad(&cfg, j);
        CHECK(fabs(grad[j] - g) < 1e-5, "%s variant %d: grad[%d] %.7f, reference %.7f",
              KIND_NAMES[kind], variant, j, grad[j], g);
      }
      double kl, outside, passing;
      reference_compound_stats(&cfg, &kl, &outside, &passing);
      CHECK(fabs(stats.approx_kl - kl) < 1e-6, "approx_kl %g vs %g", stats.approx_kl, kl);
      if (kind == JP_LOSS_COMPOUND) {
        CHECK(fabs(stats.clip_frac - outside) < 1e-6, "clip_frac %g vs %g", stats.clip_frac,
              outside);
        CHECK(fabs(stats.unclipped_sample_frac - passing) < 1e-6,
              "unclipped_sample_frac %g vs %g", stats.unclipped_sample_frac, passing);
      }
      if (variant == 0)
        printf("%-10s loss % .6f (reference % .6f)  unclipped samples %.2f elements %.2f\n",
               KIND_NAMES[kind], loss, expected, stats.unclipped_sample_frac,
               stats.unclipped_element_frac);
    }
  }
}

/* ---- error paths: code, message, outputs untouched ---- */

#define SENTINEL (-12345.0f)

typedef struct Outputs {
  float loss;
  float grad[N];
  JpLossStats stats;
} Outputs;

static void reset(Outputs *o) {
  o->loss = SENTINEL;
  for (int j = 0; j < N; j++) o->grad[j] = SENTINEL;
  o->stats.unclipped_sample_frac = o->stats.unclipped_element_frac = SENTINEL;
  o->stats.clip_frac = o->stats.approx_kl = SENTINEL;
}

static int untouched(const Outputs *o) {
  int ok = o->loss == SENTINEL && o->stats.unclipped_sample_frac == SENTINEL &&
           o->stats.unclipped_element_frac == SENTINEL && o->stats.clip_frac == SENTINEL &&
           o->stats.approx_kl == SENTINEL;
  for (int j = 0; j < N; j++) ok = ok && o->grad[j] == SENTINEL;
  return ok;
}

static void expect_error(int line, int32_t rc, int32_t code, const char *fragment,
                         const Outputs *o) {
  const char *message = jp_last_error();
  CHECK(rc == code, "line %d: rc %d, expected %d (%s)", line, rc, code, message);
  CHECK(strstr(message, fragment) != NULL, "line %d: message \"%s\" lacks \"%s\"", line,
        message, fragment);
  CHECK(untouched(o), "line %d: outputs written on failure", line);
}

/* Calls jp_policy_loss with the demo's inputs, `cfg` and sizes, writing to `o`. */
#define CALL(cfg, batch, n_sub, new_logp, old_logp, adv, active) \
  (reset(&o), jp_policy_loss(cfg, batch, n_sub, new_logp, old_logp, adv, active, &o.loss, o.grad, &o.stats))
#define EXPECT(code, fragment, rc) expect_error(__LINE__, rc, code, fragment, &o)

static void check_error_paths(void) {
  Outputs o;
  JpLossConfig good = {JP_LOSS_MIX_RATIO, 0.5f, 0.2f, 0.0f, 0};
  float nan_logp[N], inf_logp[N], nan_adv[BATCH], inf_adv[BATCH];
  memcpy(nan_logp, NEW_LOGP, sizeof nan_logp);
  memcpy(inf_logp, OLD_LOGP, sizeof inf_logp);
  memcpy(nan_adv, ADV, sizeof nan_adv);
  memcpy(inf_adv, ADV, sizeof inf_adv);
  nan_logp[5] = NAN;
  inf_logp[0] = INFINITY;
  nan_adv[2] = NAN;
  inf_adv[3] = -INFINITY;
  uint8_t bad_active[N];
  memcpy(bad_active, ACTIVE, sizeof bad_active);
  bad_active[7] = 2;

  EXPECT(JP_ERR_NULL_POINTER, "`cfg`", CALL(NULL, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, ADV, ACTIVE));
  EXPECT(JP_ERR_NULL_POINTER, "`new_logp`", CALL(&good, BATCH, N_SUB, NULL, OLD_LOGP, ADV, ACTIVE));
  EXPECT(JP_ERR_NULL_POINTER, "`old_logp`", CALL(&good, BATCH, N_SUB, NEW_LOGP, NULL, ADV, ACTIVE));
  EXPECT(JP_ERR_NULL_POINTER, "`adv`", CALL(&good, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, NULL, ACTIVE));
  reset(&o);
  EXPECT(JP_ERR_NULL_POINTER, "`loss_out`",
         jp_policy_loss(&good, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, ADV, ACTIVE, NULL, o.grad, &o.stats));
  EXPECT(JP_ERR_ZERO_SIZE, "`batch`", CALL(&good, 0, N_SUB, NEW_LOGP, OLD_LOGP, ADV, ACTIVE));
  EXPECT(JP_ERR_ZERO_SIZE, "`n_sub`", CALL(&good, BATCH, 0, NEW_LOGP, OLD_LOGP, ADV, ACTIVE));
  EXPECT(JP_ERR_SIZE_OVERFLOW, "`batch * n_sub`",
         CALL(&good, SIZE_MAX / 2, N_SUB, NEW_LOGP, OLD_LOGP, ADV, ACTIVE));
  EXPECT(JP_ERR_SIZE_OVERFLOW, "`new_logp`", CALL(&good, SIZE_MAX / 2, 1, NEW_LOGP, OLD_LOGP, ADV, ACTIVE));
  EXPECT(JP_ERR_NON_FINITE, "`new_logp`", CALL(&good, BATCH, N_SUB, nan_logp, OLD_LOGP, ADV, ACTIVE));
  EXPECT(JP_ERR_NON_FINITE, "`old_logp`", CALL(&good, BATCH, N_SUB, NEW_LOGP, inf_logp, ADV, ACTIVE));
  EXPECT(JP_ERR_NON_FINITE, "`adv`", CALL(&good, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, nan_adv, ACTIVE));
  EXPECT(JP_ERR_NON_FINITE, "`adv`", CALL(&good, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, inf_adv, ACTIVE));
  EXPECT(JP_ERR_INVALID_ARGUMENT, "`active`",
         CALL(&good, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, ADV, bad_active));

  struct {
    JpLossConfig cfg;
    const char *field;
  } bad_configs[] = {
      {{-1, 0.5f, 0.2f, 0.0f, 0}, "`kind`"},
      {{4, 0.5f, 0.2f, 0.0f, 0}, "`kind`"},
      {{JP_LOSS_MIX_LOSS, -0.1f, 0.2f, 0.0f, 0}, "`w`"},
      {{JP_LOSS_MIX_LOSS, 1.01f, 0.2f, 0.0f, 0}, "`w`"},
      {{JP_LOSS_MIX_LOSS, NAN, 0.2f, 0.0f, 0}, "`w`"},
      {{JP_LOSS_COMPOUND, 0.5f, 0.0f, 0.0f, 0}, "`clip_eps`"},
      {{JP_LOSS_COMPOUND, 0.5f, -0.1f, 0.0f, 0}, "`clip_eps`"},
      {{JP_LOSS_COMPOUND, 0.5f, 0.2f, 0.5f, 0}, "`dual_clip`"},
      {{JP_LOSS_COMPOUND, 0.5f, 0.2f, 1.0f, 0}, "`dual_clip`"},
      {{JP_LOSS_COMPOUND, 0.5f, 0.2f, 1.1f, 0}, "`dual_clip`"},
      {{JP_LOSS_COMPOUND, 0.5f, 0.2f, 0.0f, 2}, "`reduce_sum`"},
  };
  for (size_t k = 0; k < sizeof bad_configs / sizeof bad_configs[0]; k++)
    EXPECT(JP_ERR_INVALID_CONFIG, bad_configs[k].field,
           CALL(&bad_configs[k].cfg, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, ADV, ACTIVE));

  /* The optional outputs may be NULL; the result is the same. */
  float full_loss, bare_loss;
  float grad[N];
  CHECK(jp_policy_loss(&good, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, ADV, ACTIVE, &full_loss, grad,
                       NULL) == JP_OK, "%s", jp_last_error());
  CHECK(jp_policy_loss(&good, BATCH, N_SUB, NEW_LOGP, OLD_LOGP, ADV, NULL, &bare_loss, NULL,
                       NULL) == JP_OK, "%s", jp_last_error());
  CHECK(full_loss != bare_loss, "an inactive sub-action changes the loss");
}

int main(void) {
  CHECK(jp_abi_version() == JP_ABI_VERSION, "library ABI %u, header %u", jp_abi_version(),
        JP_ABI_VERSION);
  check_against_reference();
  check_error_paths();
  if (failures) {
    fprintf(stderr, "loss_demo: %d check(s) failed\n", failures);
    return 1;
  }
  printf("loss_demo: all checks passed\n");
  return 0;
}
