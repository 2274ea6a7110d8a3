#!/usr/bin/env bash
# Seed 000 Figs. 7-10 on this model, and the geometry search that chose them
# (docs/studies/figures.md). Every run is the scenario runner (deterministic); the guard is off, as the seed's
# system has none, so the comparison is of the two MPCs alone. About 10 min on 2 busy cores with
# a debug build; `cargo build --release -p stack-launcher` and STACK=target/release/stack is faster.
set -euo pipefail
cd "$(dirname "$0")/.."
STACK=${STACK:-target/debug/stack}
OUT=${OUT:-target/figures/seed000}
[ -x "$STACK" ] || cargo build -p stack-launcher

# The search: obstacle size, the lateral offset of a second obstacle beside the return path, and
# the BMI's decision time, each over a 3 x 3 grid of the (l, c) box, both controllers.
"$STACK" sweep --grid l=0.08:0.12:3,c=0.03:0.07:3,world.obstacles.0.radius_m=0.85:1.0:4 \
  --set guard.enabled=false --out "$OUT/search_radius"
"$STACK" sweep --grid l=0.08:0.12:3,c=0.03:0.07:3,world.obstacles.1.y_m=-1.05:-0.9:4 \
  --set guard.enabled=false \
  --set 'world.obstacles.1={x_m = 10.0, y_m = -1.0, radius_m = 0.5, appear_at_s = 2.5}' \
  --out "$OUT/search_second"
"$STACK" sweep --grid l=0.08:0.12:3,c=0.03:0.07:3,bmi.script.0.at_s=3.0:4.0:3 \
  --set guard.enabled=false --out "$OUT/search_decision"

# The four figures over a 5 x 5 grid: fig7..fig10 .svg/.png, figures.md, figures.csv.
"$STACK" figures --out "$OUT"
