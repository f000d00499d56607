#!/usr/bin/env bash
# Issue 40: what `gearsweep plan --base` expects of a [refine] spec's levels, against the
# levels a whole run makes. Runs level 0 as one shard and merges it (the base), prints
# plan's lines for it, does the same after level 1 with --after-1, and then (unless
# --plan-only) runs the spec whole and prints its levels and wall time.
#   scripts/plan-vs-run.sh SPEC [--after-1] [--plan-only] [--out DIR]
set -euo pipefail
spec=${1:?usage: scripts/plan-vs-run.sh SPEC [--after-1] [--plan-only] [--out DIR]}
shift
after1=0 plan_only=0 d=
while [ $# -gt 0 ]; do
  case $1 in
    --after-1) after1=1 ;;
    --plan-only) plan_only=1 ;;
    --out) d=$2; shift ;;
    *) echo "error: unknown option $1 (allowed: --after-1, --plan-only, --out DIR)" >&2; exit 2 ;;
  esac
  shift
done
g=${GEARSWEEP:-$(dirname "$0")/../target/release/gearsweep}
d=${d:-$(mktemp -d)}
rm -rf "$d/L0" "$d/M0" "$d/L1" "$d/M1" "$d/whole"
"$g" run "$spec" --shard 0/1 --out "$d/L0" --quiet >/dev/null
"$g" merge "$d/L0" --out "$d/M0" >/dev/null
"$g" plan "$spec" --base "$d/M0" | grep -E '^(estimate|expected)'
if [ "$after1" = 1 ]; then
  "$g" run "$spec" --shard 0/1 --level 1 --base "$d/M0" --out "$d/L1" --quiet >/dev/null
  "$g" merge "$d/M0" "$d/L1" --out "$d/M1" >/dev/null
  "$g" plan "$spec" --base "$d/M1" | grep -E '^expected'
fi
if [ "$plan_only" = 0 ]; then
  "$g" run "$spec" --out "$d/whole" --quiet | grep -E '^(estimate|/)' || true
  python3 -c 'import json, sys; m = json.load(open(sys.argv[1])); print("levels", m.get("levels"), "wall", round(m["wall_time_s"], 1), "s")' "$d/whole/manifest.json"
fi
