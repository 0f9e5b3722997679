#!/usr/bin/env bash
# Regenerate the beyond-the-paper results (docs/beyond_the_paper.md) on the default case:
# the tuned law (config/tuned.yaml), the comparison with its time-optimal anchor
# (docs/compare.png + table), the region-of-attraction estimate (docs/roa.png + table), the
# robustness of law pump (docs/robustness_pump.md), the campaign, the time-optimal bounds
# (docs/optimal.md), then the README's view screenshot (docs/view.png). Run from anywhere;
# `docs/regenerate.sh view` makes the screenshot alone.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
if [ "${1:-all}" != view ]; then
./dev tether-hil tune --params-file config/default.yaml --max-offset-deg 10 \
    -o config/tuned.yaml --overwrite
./dev tether-hil compare --params-file config/default.yaml --tuned config/tuned.yaml \
    --orbits 40 -o docs/compare.png | tee docs/compare.txt
./dev tether-hil roa --params-file config/default.yaml --tuned config/tuned.yaml \
    --samples 2000 --orbits 10 --jobs 2 -o docs/roa.png | tee docs/roa.txt
./dev tether-hil robustness --params-file config/pump.yaml --orbits 10 --target-deg 1 \
    --model-error --optimal 0.932 --source config/pump.yaml -o docs/robustness_pump.md \
    --overwrite
# the Monte Carlo campaign of README "Campaigns" (its table in docs/campaign.txt)
campaign_out=$(mktemp -d)
./dev tether-hil campaign config/campaigns/default.yaml -o "$campaign_out" --jobs 1 \
    | tee docs/campaign.txt
cp "$campaign_out/dispersions.png" docs/campaign_dispersions.png
cp "$campaign_out/histograms.png" docs/campaign_histograms.png
# The time-optimal bound (docs/optimal.md): the default case with 10 guesses (and its bag),
# the shipped cases with 3, the default case's variants with 2; JSON in docs/optimal/.
mkdir -p docs/optimal
optimal() { name=$1; shift; ./dev tether-hil optimal --json "$@" > "docs/optimal/$name.json"; }
optimal default --params-file config/default.yaml --bag /tmp/optimal_default --overwrite
optimal high_orbit --params-file config/cases/high_orbit.yaml --guesses 3
optimal inward --params-file config/cases/inward.yaml --guesses 3
optimal long_tether --params-file config/cases/long_tether.yaml --guesses 3
optimal scaled_500km --params-file config/cases/scaled_500km.yaml --guesses 3
optimal scaled_800km --params-file config/cases/scaled_800km.yaml --guesses 3
# A only, A <= 1 deg held 0.5 orbit (the default hold without the in-plane terminal condition)
optimal no_terminal --params-file config/default.yaml --no-terminal-in-plane --guesses 2 \
    --bag /tmp/optimal_a_only --overwrite
optimal band_0_200 --params-file config/default.yaml --tension-min 0 --tension-max 200 \
    --guesses 2
optimal target_01 --params-file config/default.yaml --target-deg 0.1 --guesses 2
./dev tether-hil bag check /tmp/optimal_default
./dev tether-hil bag check /tmp/optimal_a_only
fi

# The view: `tether-hil view` serves the reference bag's page on a free port, headless
# Chromium (Debian package chromium) photographs it, then the server is stopped (SIGTERM to
# its own process group, started by setsid).
out="$(mktemp)" profile="$(mktemp -d)"
setsid ./dev tether-hil view bags/centre_manifold --port 0 > "$out" &
server=$!
trap 'kill -TERM -- -"$server" 2>/dev/null || true; rm -rf "$out" "$profile"' EXIT
for _ in $(seq 300); do grep -q '^serving' "$out" && break; sleep 0.2; done
url="$(sed -n 's/^serving .* on \(http[^ ]*\) .*/\1/p' "$out")"
[ -n "$url" ] || { echo "regenerate: tether-hil view did not start" >&2; exit 1; }
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --hide-scrollbars --window-size=1400,640 \
    --screenshot=docs/view.png "$url"
kill -TERM -- -"$server"
wait "$server" || true
trap 'rm -rf "$out" "$profile"' EXIT
