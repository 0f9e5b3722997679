#!/usr/bin/env bash
# Regenerate the beyond-the-paper results (docs/beyond_the_paper.md) on the default case:
# the tuned law (config/tuned.yaml), the comparison (docs/compare.png + table) and the
# region-of-attraction estimate (docs/roa.png + table), and the robustness of law pump
# (docs/robustness_pump.md). Run from the repository root.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./dev tether-hil tune --params-file config/default.yaml --max-offset-deg 10 \
    -o config/tuned.yaml --overwrite
./dev tether-hil compare --params-file config/default.yaml --tuned config/tuned.yaml \
    --orbits 40 -o docs/compare.png | tee docs/compare.txt
./dev tether-hil roa --params-file config/default.yaml --tuned config/tuned.yaml \
    --samples 2000 --orbits 10 --jobs 2 -o docs/roa.png | tee docs/roa.txt
./dev tether-hil robustness --params-file config/pump.yaml --orbits 10 --target-deg 1 \
    --source config/pump.yaml -o docs/robustness_pump.md --overwrite
