#!/usr/bin/env bash
# Regenerate the simulated traces of replay/ from their scenarios (deterministic: same
# scenario and seed, same trace). Their expected outcomes are in replay/expected.toml.
set -euo pipefail
cd "$(dirname "$0")/.."
for s in b8_increasing b8_decreasing sliprings oil_step runup dirty; do
  cargo run --quiet -- simulate --machine config/machines/tg9.toml \
    --scenario "config/scenarios/$s.toml" -o "replay/$s.mcap"
done
# The same increasing spiral with JSON messages on Zenoh keys (the other encoding).
cargo run --quiet -- simulate --machine config/machines/tg9.toml \
  --scenario config/scenarios/b8_increasing.toml --encoding json -o replay/b8_increasing_json.mcap
