#!/usr/bin/env bash
# Reproduces policies/search-iris-cover: DART of the privileged coverage teacher
# (scoutflow_imitation::cover) at a 0.5 m view radius, then DAgger rounds in which the policy of the
# round before flies and the teacher labels every step (docs/imitation.md, "a privileged teacher
# for DAgger" and "a teacher that sees what the learner sees"). About 30 minutes on 2 cores with
# nothing else running.
#
#   bash policies/configs/search-iris-cover.sh OUT_DIR [ROUNDS]
#
# Writes OUT_DIR/rK/search-iris-cover.{onnx,json} for K = 0..ROUNDS (default 6; the shipped
# policy is round 6) and prints each round's case 1 figures (empty room, 0.5 m). The data sets
# go to /tmp/dart/cv-*, as the config says. Every step is seeded: one run, one result.
#
# The teacher reads the true pose and the map manager's belief (`belief-map`: the cells the
# learner's sector distances show), keeps its lanes 0.55 m from the walls (so that a 0.5 m
# camera sees the corner cells) and its avoidance at 0.45 m. The net turns its goal into an
# action with step gain 0.35 (config), which damps the velocity loop it closes through the
# measured velocity.
set -euo pipefail
out=${1:?usage: search-iris-cover.sh OUT_DIR [ROUNDS]}
rounds=${2:-6}
here=$(cd "$(dirname "$0")/../.." && pwd)
cd "$here"
py=${PYTHON:-python}
target=${CARGO_TARGET_DIR:-$here/target}
cargo build -q --bin scoutflow
collect=("$target/debug/scoutflow" collect cover)
check=("$target/debug/scoutflow" eval cover --rooms empty --view-radius 0.5 --seed 1000 --trials 20)
teacher=(--wall 0.55 --end-wall 0.55 --d-safe 0.45)
mkdir -p "$out" /tmp/dart
# Round 0: DART (the teacher flies, N(0, 0.06) on its actions), two data sets, 10 epochs.
for s in 1 2; do
  [ -f /tmp/dart/cv-s$s.bin ] || "${collect[@]}" "${teacher[@]}" --out /tmp/dart/cv-s$s --episodes 600 --seed $s --noise 0.06 --threads 2 --p-obstacle 0 --shipped-every 2 --view-radius 0.5 --source belief-map
done
base=policies/configs/search-iris-cover.toml
extra='"/tmp/dart/cv-s2"'
config() { # extra epochs learning_rate -> a config of round K
  sed -e "s#^extra = .*#extra = [$1]#" -e "s/^epochs = .*/epochs = $2/" \
      -e "s/^learning_rate = .*/learning_rate = $3/" "$base"
}
config "$extra" 10 0.002 > "$out/r0.toml"
"$py" -m scoutflow.imitate2 "$out/r0.toml" --out-dir "$out/r0"
"${check[@]}" --policy "$out/r0/search-iris-cover.onnx" | tail -2
# Rounds 1..: the last round's policy flies, the teacher flies a share beta of the steps; the
# net is fine-tuned from the last round's on all the data so far, 4 epochs at lr 0.001.
betas=(0 0.5 0.3 0.2 0.1 0.1 0.1)
for k in $(seq 1 "$rounds"); do
  prev="$out/r$((k - 1))/search-iris-cover.onnx"
  [ -f /tmp/dart/cv-r$k.bin ] || "${collect[@]}" "${teacher[@]}" --out /tmp/dart/cv-r$k --episodes 600 --seed $((100 + k)) --threads 2 \
    --p-obstacle 0 --shipped-every 2 --view-radius 0.5 --source belief-map --learner "$prev" --beta "${betas[$k]:-0.1}"
  extra="$extra, \"/tmp/dart/cv-r$k\""
  config "$extra" 4 0.001 > "$out/r$k.toml"
  "$py" -m scoutflow.imitate2 "$out/r$k.toml" --out-dir "$out/r$k" --init "$prev"
  "${check[@]}" --policy "$out/r$k/search-iris-cover.onnx" | tail -2
done
