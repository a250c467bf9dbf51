"""Command line: ``codesign build-fmu`` and ``codesign fly``."""
from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import pathlib
import sys
import time

from . import __version__
from .errors import CodesignError, FMUError, SimulationError, ToolchainError

log = logging.getLogger("codesign")

FLIGHT_OUTPUTS = ("x", "y", "z", "phi", "theta", "psi", "Theta", "Phi", "Psi", "L_t", "alpha", "beta",
                  "v_app", "power_factor", "tension")


def _parse_assignments(items):
    values = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise FMUError(f"--set {item!r}: expected NAME=VALUE")
        try:
            values[name.strip()] = float(text)
        except ValueError:
            raise FMUError(f"--set {item!r}: {text!r} is not a number") from None
    return values


def cmd_build_fmu(args):
    from .fmubuild import build_fmu

    path = build_fmu("bat", out=args.out, force=args.force)
    print(path)
    return 0


def cmd_fly(args):
    """Open-loop BAT flight with fixed tethers in the base flow: the plant's
    own equilibrium (calibration target 1 of docs/bat_model.md)."""
    from .fmubuild import build_fmu
    from .plant import FMUPlant

    fmu = pathlib.Path(args.fmu) if args.fmu else build_fmu("bat")
    params = _parse_assignments(args.set)
    out_dir = pathlib.Path(args.out) if args.out else None
    dt = args.dt
    n_steps = int(round(args.duration / dt))
    rows, status, reason = [], "ok", ""
    wall = time.perf_counter()
    with FMUPlant(fmu, outputs=FLIGHT_OUTPUTS) as plant:
        y = plant.reset(params)
        rows.append((0.0, *y))
        try:
            for k in range(n_steps):
                y = plant.step(dt)
                rows.append((plant.time, *y))
        except SimulationError as exc:
            status, reason = "failed", exc.reason
    wall = time.perf_counter() - wall
    last = dict(zip(FLIGHT_OUTPUTS, rows[-1][1:]))
    summary = {
        "status": status,
        "reason": reason,
        "fmu": str(fmu),
        "parameters": params,
        "simulated_seconds": rows[-1][0],
        "wall_seconds": wall,
        "final": last,
        "zenith_deg": math.degrees(last["Phi"]),
    }
    if out_dir:
        out_dir.mkdir(parents=True, exist_ok=True)
        with open(out_dir / "trace.csv", "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(("time",) + FLIGHT_OUTPUTS)
            writer.writerows(rows)
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"BAT open-loop flight: {summary['simulated_seconds']:.1f} s simulated in {wall:.2f} s wall")
    print(f"  zenith {math.degrees(last['Phi']):.2f} deg, azimuth {math.degrees(last['Theta']):.2f} deg, "
          f"altitude {last['z']:.3f} m, tension {last['tension']:.3f} N, pitch {math.degrees(last['theta']):.2f} deg")
    if out_dir:
        print(f"  wrote {out_dir / 'trace.csv'} and {out_dir / 'summary.json'}")
    if status != "ok":
        print(f"codesign fly: flight failed: {reason}", file=sys.stderr)
        return 1
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="codesign", description=__doc__)
    parser.add_argument("--version", action="version", version=f"codesign {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log what happens")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build-fmu", help="build the bundled BAT FMU (cached); prints its path last")
    p.add_argument("--out", help="also copy the FMU to this file or folder")
    p.add_argument("--force", action="store_true", help="rebuild even if cached")
    p.set_defaults(func=cmd_build_fmu)

    p = sub.add_parser("fly", help="open-loop BAT flight with fixed tethers (plant equilibrium)")
    p.add_argument("--fmu", help="FMU to fly (default: the bundled BAT, built on demand)")
    p.add_argument("--duration", type=float, default=60.0, help="simulated seconds (default 60)")
    p.add_argument("--dt", type=float, default=0.025, help="communication step, s (default 0.025)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="FMU parameter (SI units)")
    p.add_argument("--out", help="folder for trace.csv and summary.json")
    p.set_defaults(func=cmd_fly)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except ToolchainError as exc:
        print(f"codesign {args.command}: {exc}", file=sys.stderr)
        return 2
    except CodesignError as exc:
        print(f"codesign {args.command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"codesign {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
