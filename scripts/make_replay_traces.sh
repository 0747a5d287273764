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
# Issue 21: ordinary plant behaviour and sensor faults (quiet), and the spirals that must
# still be warned of early; two probes (B8X, B8Y), 10 s samples.
for s in load_steps drift oil_oscillation speed_wander speed_random_walk \
  coastdown_slow_roll steady spikes frozen_probe dead_probe \
  spiral_rub spiral_load_steps spiral_low_snr spiral_frozen_probe; do
  cargo run --quiet -- simulate --machine config/machines/tg9.toml \
    --scenario "config/scenarios/$s.toml" -o "replay/$s.mcap"
done
