#!/usr/bin/env bash
# Brute-force ground truth of the square-wave co-design study
# (scenarios/study_squarewave_gp_rgp.toml, dissertation chapter 6): one
# fixed-parameter episode per point of a grid over the plant (x_cm, net
# buoyancy: 6 x 6) and the controller (a_sq: 5 values, T_sq: every second
# from 3 to 15 s), each as long as the study's own fixed-parameter episodes
# (30 s warm-up, then the power factor of eq 24 over 120 s).  Two sweeps
# (odd and even periods) so that either can be rerun alone: 2340 episodes,
# about 25 min on two cores.  Issue 17 widened the study's space to x_cm
# 0.42: a third sweep adds that column (390 episodes), and two more refine
# the grid around its two optima (390 episodes, below).  Each sweep runs
# only when its sweep.csv is missing (delete it to run it again); results
# cached in bench/ground_truth/.
#   bash bench/squarewave_grid.sh [path/to/codesign] [workers]
set -euo pipefail
cd "$(dirname "$0")/.."
codesign=${1:-.venv/bin/codesign}
workers=${2:-0}
grid="--grid x_cm=0.44:0.54:6 --grid net_buoyancy=0.1:0.3:6 --grid a_sq=5:25:5"
sweep() {  # sweep OUT GRID...: one cached sweep of fixed-parameter episodes as long as the study's
    local out=bench/ground_truth/$1; shift
    [ -f "$out/sweep.csv" ] && return 0
    "$codesign" sweep scenarios/squarewave.toml -q --workers "$workers" --set duration=150 --set window_start=30 \
        "$@" --best-over T_sq --out "$out"
}
sweep squarewave_grid $grid --grid T_sq=3:15:7
sweep squarewave_grid_even $grid --grid T_sq=4:14:6
sweep squarewave_grid_x042 --grid x_cm=0.42 --grid net_buoyancy=0.1:0.3:6 --grid a_sq=5:25:5 --grid T_sq=3:15:13
# Local refinement (issue 17): the regular grid's best inside the widened space
# is J = 1.684 at (x_cm 0.42, net buoyancy 0.18, a_sq 25, T_sq 11), an isolated
# value between failures (1.441 at T_sq 10, 1.406 at 12; slack tether or yaw
# divergence at net buoyancy 0.14 from T_sq 8); the best at the period every
# plant peaks at is 1.621 at (0.42, 0.14, 25, 5).  Both neighbourhoods are
# refined: 0.01 in x_cm, 0.01-0.02 in net buoyancy, 1 deg in a_sq, 0.25 s in
# T_sq.  390 episodes.
sweep squarewave_grid_refined --grid x_cm=0.42,0.43 --grid net_buoyancy=0.16,0.17,0.18,0.19,0.2 --grid a_sq=24,25 \
    --grid T_sq=10:12:9
sweep squarewave_grid_refined_T5 --grid x_cm=0.42,0.43,0.44 --grid net_buoyancy=0.1,0.12,0.14,0.16,0.18 \
    --grid a_sq=24,25 --grid T_sq=4.25:5.75:7
# The last step: the best designs flown as long as a nested episode (1500 s).
# The 150 s episodes cannot tell a design that flies from one about to fall:
# the grid's best (1.684 at T_sq 11 s) hits the ground at 171 s.  Cached in
# bench/ground_truth/squarewave_long/long.csv.
long_workers=$workers; [ "$long_workers" = 0 ] && long_workers=$(nproc)
"$(dirname "$codesign")/python" bench/squarewave_long.py --workers "$long_workers"
