#!/usr/bin/env bash
# Calibration sweeps of docs/calibration.md (targets 2-5 of the BAT model).
# Writes docs/calibration/<target>/sweep.csv and sweep.md; about 5 minutes on 2 cores.
#   bash bench/calibration.sh [path/to/codesign]
set -euo pipefail
cd "$(dirname "$0")/.."
codesign=${1:-.venv/bin/codesign}
out=docs/calibration
"$codesign" sweep scenarios/stationary.toml -q --grid theta_sp=0:20:11 --out $out/target2_pitch
"$codesign" sweep scenarios/stationary.toml -q --grid x_cm=0.42:0.54:4 --grid K_A=0.6,0.8,1,1.25,1.5,2 \
    --grid theta_sp=4:16:13 --best-over theta_sp --out $out/target3_coupling
"$codesign" sweep scenarios/squarewave.toml -q --grid a_sq=5:25:5 --grid T_sq=3:15:7 --out $out/target4_squarewave
"$codesign" sweep scenarios/crosswind.toml -q --grid Theta_lim=0:20:5 --grid beta_bar_sp=0:5:3 --out $out/target5_crosswind
