#!/usr/bin/env bash
# Reproduces policies/search-iris-cover-obstacle: DART of the privileged coverage teacher
# (scoutflow_imitation::cover, reading the true pose and the belief) at the default 1 m camera in
# random rooms, 85 % with a box, then DAgger rounds in which the policy of the round before flies
# and the teacher labels every step (docs/imitation.md, "a teacher that sees what the learner
# sees").
#
#   bash policies/configs/search-iris-cover-obstacle.sh OUT_DIR [ROUNDS]
#
# Writes OUT_DIR/rK/search-iris-cover-obstacle.{onnx,json} for K = 0..ROUNDS (default 6; the
# shipped policy is the last round) and prints each round's case 1 figures (one-obstacle room,
# 1 m). The data sets go to /tmp/dart/co-*, as the config says. Every step is seeded.
set -euo pipefail
out=${1:?usage: search-iris-cover-obstacle.sh OUT_DIR [ROUNDS]}
rounds=${2:-6}
here=$(cd "$(dirname "$0")/../.." && pwd)
cd "$here"
py=${PYTHON:-python}
target=${CARGO_TARGET_DIR:-$here/target}
cargo build -q --bin scoutflow
collect=("$target/debug/scoutflow" collect cover)
check() { "$target/debug/scoutflow" eval cover --rooms one-obstacle --view-radius 1 --seed 1000 --trials 20 --policy "$1" | tail -2; }
mkdir -p "$out" /tmp/dart
for s in 1 2; do
  [ -f /tmp/dart/co-s$s.bin ] || "${collect[@]}" --out /tmp/dart/co-s$s --episodes 600 --seed $s --noise 0.06 --threads 2 --p-obstacle 0.85 --shipped-every 2 --view-radius 1.0 --source belief-map
done
base=policies/configs/search-iris-cover-obstacle.toml
extra='"/tmp/dart/co-s2"'
config() { # extra epochs learning_rate -> a config of round K
  sed -e "s#^extra = .*#extra = [$1]#" -e "s/^epochs = .*/epochs = $2/" \
      -e "s/^learning_rate = .*/learning_rate = $3/" "$base"
}
config "$extra" 10 0.002 > "$out/r0.toml"
"$py" -m scoutflow.imitate2 "$out/r0.toml" --out-dir "$out/r0"
check "$out/r0/search-iris-cover-obstacle.onnx"
betas=(0 0.5 0.3 0.2 0.1 0.1 0.1)
for k in $(seq 1 "$rounds"); do
  prev="$out/r$((k - 1))/search-iris-cover-obstacle.onnx"
  [ -f /tmp/dart/co-r$k.bin ] || "${collect[@]}" --out /tmp/dart/co-r$k --episodes 600 --seed $((100 + k)) --threads 2 \
    --p-obstacle 0.85 --shipped-every 2 --view-radius 1.0 --source belief-map --learner "$prev" --beta "${betas[$k]:-0.1}"
  extra="$extra, \"/tmp/dart/co-r$k\""
  config "$extra" 4 0.001 > "$out/r$k.toml"
  "$py" -m scoutflow.imitate2 "$out/r$k.toml" --out-dir "$out/r$k" --init "$prev"
  check "$out/r$k/search-iris-cover-obstacle.onnx"
done
