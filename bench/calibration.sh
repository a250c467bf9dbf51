#!/usr/bin/env bash
# Calibration sweeps of docs/calibration.md (targets 2-5 of the BAT model).
# Writes docs/calibration/<target>/sweep.csv and sweep.md; about 5 minutes on 2 cores.
#   bash bench/calibration.sh [path/to/codesign]
set -euo pipefail
cd "$(dirname "$0")/.."
codesign=${1:-.venv/bin/codesign}
out=docs/calibration
"$codesign" sweep scenarios/stationary.toml -q --grid theta_sp=0:20:11 --out $out/target2_pitch
"$codesign" sweep scenarios/stationary.toml -q --grid x_cm=0.42:0.54:4 --grid K_A=0.3,0.4,0.5,0.6,0.8,1,1.5 \
    --grid theta_sp=4:16:13 --best-over theta_sp --out $out/target3_coupling
"$codesign" sweep scenarios/squarewave.toml -q --grid a_sq=5:25:5 --grid T_sq=3:15:7 --out $out/target4_squarewave
"$codesign" sweep scenarios/crosswind.toml -q --grid Theta_lim=0:20:5 --grid beta_bar_sp=0:5:3 --out $out/target5_crosswind
# the unstable corner of the square-wave study: far-forward centre of mass, nearly neutral buoyancy
"$codesign" sweep scenarios/squarewave.toml -q --grid x_cm=0.42,0.56 --grid net_buoyancy=0.05,0.4 \
    --grid a_sq=5,25 --grid T_sq=3,15 --out $out/target4_corners
"$(dirname "$codesign")/python" bench/fill_report.py bench/calibration_template.md docs/calibration.md
