#!/usr/bin/env bash
# The play-only header against the play-only library: every function jointppo_policy.h declares
# is one libjointppo_policy.so exports and the other way round, and a C file that takes the
# address of each declared function compiles and links against libjointppo_policy.so alone and
# against libjointppo_policy.a alone (with only the system libraries). So a C user of the
# play-only library sees no declaration (an agent function, say) that would not link.
#
# usage: policy_header_exports.sh CC INCLUDE_DIR LIBJOINTPPO_POLICY_SO LIBJOINTPPO_POLICY_A WORKDIR
set -euo pipefail
cc=$1 include=$2 so=$3 a=$4 work=$5
header=$include/jointppo_policy.h
fail() { printf 'FAIL policy_header_exports: %s\n' "$*" >&2; exit 1; }
mkdir -p "$work"

# The declared functions: each `jp_name(` left once the preprocessor has dropped the comments
# (the status codes are JP_ macros, gone by then; this header includes only system headers).
declared=$("$cc" -E -P -x c "$header" | grep -oE '\bjp_[a-z0-9_]+[[:space:]]*\(' \
  | sed 's/[[:space:]]*($//' | sort -u)
exported=$(nm -D --defined-only "$so" | awk 'NF == 3 {print $3}' | sort -u)
[ -n "$declared" ] || fail "$header declares no jp_ function"
if [ "$declared" != "$exported" ]; then
  fail "$header and ${so##*/} differ (< declared only, > exported only):"$'\n'"$(
    diff <(printf '%s\n' "$declared") <(printf '%s\n' "$exported") | grep '^[<>]')"
fi

# -Werror: a name the header does not declare is an error, not an implicit declaration.
{
  printf '#include "jointppo_policy.h"\n\ntypedef void (*any_fn)(void);\nstatic const any_fn declared[] = {\n'
  printf '  (any_fn)%s,\n' $declared
  printf '};\n\nint main(void) {\n'
  printf '  for (size_t i = 0; i < sizeof declared / sizeof declared[0]; i++)\n'
  printf '    if (declared[i] == NULL) return 1;\n  return 0;\n}\n'
} >"$work/policy_header_exports.c"
flags=(-std=c11 -Wall -Wextra -Wpedantic -Werror -I "$include")
"$cc" "${flags[@]}" "$work/policy_header_exports.c" "$so" -Wl,-rpath,"$(dirname "$so")" \
  -o "$work/policy_header_exports_shared" || fail "does not link against ${so##*/} alone"
"$cc" "${flags[@]}" "$work/policy_header_exports.c" "$a" -lpthread -ldl -lm \
  -o "$work/policy_header_exports_static" || fail "does not link against ${a##*/} alone"
"$work/policy_header_exports_shared" && "$work/policy_header_exports_static" \
  || fail "a declared function's address is NULL"
printf 'policy_header_exports: %d functions, declared = exported, linked shared and static\n' \
  "$(wc -w <<<"$declared")"
