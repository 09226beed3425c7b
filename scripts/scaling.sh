#!/usr/bin/env bash
# Solve time of `idvd solve` against the number of evaluation points (Table 2's maneuver),
# median of --repeat runs, as printed in the README. Usage: scripts/scaling.sh [repeat]
set -euo pipefail
cd "$(dirname "$0")/.."
repeat=${1:-5}
cargo build --release --quiet
bin=target/release/idvd
tmp=$(mktemp -d)
printf "| order | feasibility | N | t_f | median solve time (ms) |\n|---|---|---|---|---|\n"
for order in 5 7; do
  for feas in points continuous; do
    for n in 25 50 100 200 500 1000; do
      sed -e "s/^order = .*/order = $order/" -e "s/^points = .*/points = $n/" -e "s/^feasibility = .*/feasibility = \"$feas\"/" \
        examples/table2_case1_180.toml > "$tmp/spec.toml"
      "$bin" solve "$tmp/spec.toml" --repeat "$repeat" --quiet --json "$tmp/out.json"
      python3 -c "import json,sys; d=json.load(open('$tmp/out.json')); print(f\"| $order | $feas | $n | {d['tf']:.4f} | {1e3*d['solve_time_s']:.1f} |\")"
    done
  done
done
rm -rf "$tmp"
