/* CHECK(cond, fmt, ...): counts a failed check in `failures` and reports it with its place.
 * Shared by the C examples, each of which includes it once. */
#ifndef JOINTPPO_EXAMPLES_CHECK_H
#define JOINTPPO_EXAMPLES_CHECK_H

#include <stdio.h>

static int failures = 0;

#define CHECK(cond, ...)                                   \
  do {                                                     \
    if (!(cond)) {                                         \
      failures++;                                          \
      fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__); \
      fprintf(stderr, __VA_ARGS__);                        \
      fprintf(stderr, "\n");                               \
    }                                                      \
  } while (0)

#endif
