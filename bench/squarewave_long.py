"""Long flights of the square-wave study's best designs (issue 17): the
ground truth's last step, and the judge of every study's final design.

The grid of bench/squarewave_grid.sh flies each design for 150 s (30 s
warm-up, J over 120 s), as long as the studies' own fixed-parameter
episodes.  That is too short to judge the best of them: its best, J = 1.684
at (x_cm 0.42, net buoyancy 0.18, a_sq 25 deg, T_sq 11 s), hits the ground
21 s after its window ends, and the erratic long-period designs near it
average 0.13 less over a longer flight.  A design counts only if it flies
as long as one of the nested study's episodes (1500 s) at fixed
parameters; its J is then the mean over the whole flight after the warm-up
(eq 24), which for a regular design equals its 120 s value.

    .venv/bin/python bench/squarewave_long.py [--workers 2] [--within 0.10]

flies every grid design inside the nested study's plant space whose 150 s J
is within ``--within`` of the grid's best, and caches the flights in
bench/ground_truth/squarewave_long/long.csv (delete it to fly them again).
bench/bench_study.py reads it, and flies the studies' final designs the
same way (:func:`fly_long`).
"""
from __future__ import annotations

import argparse
import csv
import pathlib
import sys
from concurrent.futures import ProcessPoolExecutor

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from codesign.episode import run_episode_on  # noqa: E402
from codesign.scenario import load_scenario  # noqa: E402
from codesign.study import episode_config  # noqa: E402

NESTED = REPO / "scenarios" / "study_squarewave_gp_rgp.toml"
SIMULTANEOUS = REPO / "scenarios" / "study_squarewave_simultaneous.toml"  # its design space holds all four
GROUND_TRUTH = REPO / "bench" / "ground_truth"
COARSE = ("squarewave_grid", "squarewave_grid_even", "squarewave_grid_x042")
REFINED = ("squarewave_grid_refined", "squarewave_grid_refined_T5")  # around the regular grid's two optima
LONG_CSV = GROUND_TRUTH / "squarewave_long" / "long.csv"
NAMES = ("x_cm", "net_buoyancy", "a_sq", "T_sq")
FIELDS = NAMES + ("J_150", "status", "J_long", "flown_seconds", "reason")


def grid_rows(space, sweeps=COARSE + REFINED):
    """Every episode of the named sweeps inside the nested study's plant space (typed units)."""
    bounds = {n: (lo / u[1], hi / u[1]) for n, lo, hi, u in zip(space.names, space.lower, space.upper, space.units)}
    rows = []
    for name in sweeps:
        path = GROUND_TRUTH / name / "sweep.csv"
        if not path.exists():
            raise SystemExit(f"{path}: missing; run `bash bench/squarewave_grid.sh` first")
        rows += [row for row in csv.DictReader(open(path))
                 if all(lo - 1e-9 <= float(row[n]) <= hi + 1e-9 for n, (lo, hi) in bounds.items())]
    return rows


def _flight(design):
    """One fixed-parameter flight of ``design`` (typed units) as long as a nested episode, J after the warm-up."""
    nested, simultaneous = load_scenario(NESTED), load_scenario(SIMULTANEOUS)
    space = simultaneous.design
    point = [float(design[n]) * u[1] for n, u in zip(space.names, space.units)]
    config = episode_config(simultaneous, point, 0, adaptive=False)
    warmup = nested.adapter.warmup
    config.duration = nested.duration
    config.window = (warmup, nested.duration)  # the episode ends with its window: the window is the whole flight
    result = run_episode_on(simultaneous.fmu_path(), config)
    return {"status": result.status, "J_long": result.J, "flown_seconds": result.simulated_seconds,
            "reason": result.reason or ""}


def fly_long(designs, workers=2):
    """:func:`_flight` of each design (dicts of NAMES, typed units), in order."""
    designs = [{n: float(d[n]) for n in NAMES} for d in designs]
    if workers <= 1:
        return [_flight(d) for d in designs]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(_flight, designs))


def read_long():
    """The cached long flights (typed units, floats; J_long None where the flight failed)."""
    if not LONG_CSV.exists():
        raise SystemExit(f"{LONG_CSV}: missing; run `python bench/squarewave_long.py` first")
    rows = []
    for row in csv.DictReader(open(LONG_CSV)):
        rows.append({**{n: float(row[n]) for n in NAMES}, "J_150": float(row["J_150"]), "status": row["status"],
                     "J_long": float(row["J_long"]) if row["J_long"] else None,
                     "flown_seconds": float(row["flown_seconds"]), "reason": row["reason"]})
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--within", type=float, default=0.10,
                        help="fly every design whose 150 s J is within this fraction of the grid's best")
    args = parser.parse_args()
    if LONG_CSV.exists():
        print(f"{LONG_CSV.relative_to(REPO)}: cached (delete it to fly again)")
        return
    ok = [r for r in grid_rows(load_scenario(NESTED).design) if r["status"] == "ok"]
    best = max(float(r["J"]) for r in ok)
    unique = {}
    for r in ok:  # the sweeps overlap: one flight per design
        key = tuple(round(float(r[n]), 6) for n in NAMES)
        if float(r["J"]) >= (1.0 - args.within) * best:
            unique[key] = float(r["J"])
    designs = sorted(unique, key=lambda k: -unique[k])
    print(f"flying {len(designs)} designs with a 150 s J >= {(1.0 - args.within) * best:.4f} for "
          f"{load_scenario(NESTED).duration:g} s each", flush=True)
    flights = fly_long([dict(zip(NAMES, d)) for d in designs], args.workers)
    LONG_CSV.parent.mkdir(parents=True, exist_ok=True)
    with open(LONG_CSV, "w", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        writer.writeheader()
        for design, flight in zip(designs, flights):
            writer.writerow({**dict(zip(NAMES, design)), "J_150": unique[design], **flight,
                             "J_long": "" if flight["J_long"] is None else flight["J_long"]})
    failed = sum(1 for f in flights if f["status"] != "ok")
    print(f"{LONG_CSV.relative_to(REPO)}: {len(designs)} flights, {failed} failed")


if __name__ == "__main__":
    main()
