#!/usr/bin/env bash
# The prepared GPU check (issue 16): env vs raw-physics throughput of the warp backend at the
# paper's env counts, then a few LLC training iterations of the paper profile. Run from the
# checkout on a machine with one GPU, in an environment made by `make setup-dev` (warp is in the
# dev extra); about 10 minutes. Output: JSON lines under ${OUT:-gpu_check}/.
set -euo pipefail
out=${OUT:-gpu_check}
mkdir -p "$out"
export GIT_PYTHON_REFRESH=quiet
lucid=${LUCID:-.venv/bin/lucid}
nvidia-smi --query-gpu=name,memory.total --format=csv > "$out/gpu.csv" || true
timeout 420 "$lucid" bench sim --backend warp --envs 1024 --envs 4096 --envs 8192 --steps 100 --json > "$out/bench_sim_warp.json"
timeout 240 "$lucid" bench train --profile paper --iterations 2 --json > "$out/bench_train_paper.json"
cat "$out"/*.json
