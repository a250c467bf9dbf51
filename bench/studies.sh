#!/usr/bin/env bash
# Inner-loop studies of docs/studies.md (issue 4), each beside a brute-force sweep.
#   bash bench/studies.sh [path/to/codesign]
set -euo pipefail
cd "$(dirname "$0")/.."
codesign=${1:-.venv/bin/codesign}
out=docs/studies
# (a) stationary flight, pitch set-point in [0, 20] deg from 2 deg (Table 4, Fig 16-17)
"$codesign" adapt scenarios/adapt_stationary.toml --start theta_sp=2 --start theta_sp=6 --start theta_sp=14 \
    --start theta_sp=18 --out $out/a_stationary_rgp
"$codesign" sweep scenarios/stationary.toml -q --grid theta_sp=0:20:21 --out $out/a_stationary_sweep
# (b) simulated crosswind, (Theta_lim, beta_bar_sp) with eq 91 (Table 5, Fig 20-21), four starts;
#     brute force over the same space, and a wider one
"$codesign" adapt scenarios/adapt_crosswind.toml --start Theta_lim=10,beta_bar_sp=2.5 --start Theta_lim=2,beta_bar_sp=4 \
    --start Theta_lim=18,beta_bar_sp=1 --start Theta_lim=5,beta_bar_sp=0.5 --out $out/b_crosswind_rgp
"$codesign" sweep scenarios/crosswind.toml -q --grid Theta_lim=0:20:11 --grid beta_bar_sp=0:5:11 --out $out/b_crosswind_sweep
"$codesign" sweep scenarios/crosswind.toml -q --grid Theta_lim=0:40:9 --grid beta_bar_sp=-10:10:9 --out $out/b_crosswind_wide
# (c) square-wave crosswind, (a_sq, T_sq), three initial conditions (Tables 6-7);
#     brute force: docs/calibration/target4_squarewave
"$codesign" adapt scenarios/adapt_squarewave.toml --start a_sq=7,T_sq=5 --start a_sq=10,T_sq=8 \
    --start a_sq=10,T_sq=10 --out $out/c_squarewave_rgp
# (d) Pareto fronts of extremum seeking against RGP-C (Fig 18); brute force at the other two plants
#     (x_cm = 0.48 is (a)'s sweep)
"$(dirname "$codesign")/python" bench/pareto.py --out $out/d_pareto
"$codesign" sweep scenarios/stationary.toml -q --set x_cm=0.44 --grid theta_sp=0:20:21 --out $out/d_sweep_x044
"$codesign" sweep scenarios/stationary.toml -q --set x_cm=0.52 --grid theta_sp=0:20:21 --out $out/d_sweep_x052
"$(dirname "$codesign")/python" bench/fill_report.py bench/studies_template.md docs/studies.md
