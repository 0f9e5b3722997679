#!/usr/bin/env bash
# Regenerate the beyond-the-paper results (docs/beyond_the_paper.md) on the default case:
# the tuned law (config/tuned.yaml), the comparison with its time-optimal anchor
# (docs/compare.png + table) and the region-of-attraction estimate (docs/roa.png + table).
# Run from the repository root.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./dev tether-hil tune --params-file config/default.yaml --max-offset-deg 10 \
    -o config/tuned.yaml --overwrite
./dev tether-hil compare --params-file config/default.yaml --tuned config/tuned.yaml \
    --orbits 40 -o docs/compare.png | tee docs/compare.txt
./dev tether-hil roa --params-file config/default.yaml --tuned config/tuned.yaml \
    --samples 2000 --orbits 10 --jobs 2 -o docs/roa.png | tee docs/roa.txt
# The time-optimal bound (docs/optimal.md): the default case with 10 guesses (and its bag),
# the shipped cases with 3, the default case's variants with 2; JSON in docs/optimal/.
mkdir -p docs/optimal
optimal() { name=$1; shift; ./dev tether-hil optimal --json "$@" > "docs/optimal/$name.json"; }
optimal default --params-file config/default.yaml --bag /tmp/optimal_default --overwrite
optimal high_orbit --params-file config/cases/high_orbit.yaml --guesses 3
optimal inward --params-file config/cases/inward.yaml --guesses 3
optimal long_tether --params-file config/cases/long_tether.yaml --guesses 3
optimal no_terminal --params-file config/default.yaml --no-terminal-in-plane --guesses 2
optimal band_0_200 --params-file config/default.yaml --tension-min 0 --tension-max 200 \
    --guesses 2
optimal target_01 --params-file config/default.yaml --target-deg 0.1 --guesses 2
./dev tether-hil bag check /tmp/optimal_default
