"""Builds the test suite's own FMUs: hand-written C and modelDescription.xml
compiled with gcc and zipped here (no CMake, no code generator), so that
codesign is tested against FMUs made differently from the bundled BAT.

    python tests/fmus/build.py oscillator [--out PATH]     # prints the .fmu path

Complete FMUs:

    oscillator       FMI 2.0, model exchange and co-simulation (Oscillator.fmu)
    statespace3      FMI 3.0, model exchange and co-simulation, array parameters (StateSpace3.fmu)

The conformance shapes (tests/test_conformance.py runs every command on
each); the FMI 2.0 ones share the fmi2 functions of fmi2model/:

    decay            FMI 2.0, model exchange and co-simulation, no inputs and no
                     units anywhere: dx/dt = -x/tau + b, outputs x, y = x^2 (Decay.fmu)
    events           FMI 2.0 model exchange: a bouncing ball under a force input F, a
                     state event (height indicator), a time event (t_release) and a
                     step event (lift-off); Integer and Boolean outputs (Events.fmu)
    rigid            FMI 2.0 co-simulation only, canHandleVariableCommunicationStepSize
                     and canGetAndSetFMUstate false: fmi2DoStep refuses any step but
                     the DefaultExperiment stepSize 0.01 s; one input, no units (Rigid.fmu)
    discard          FMI 2.0 co-simulation: x' = a x + u, fmi2DoStep returns fmi2Discard
                     (and logs why) once |x| exceeds the parameter limit (Discard.fmu)
    chatty           FMI 2.0 co-simulation that logs through the logger callback on
                     instantiation, every log_every steps and on termination, whatever
                     the logging flag; categories in LogCategories (Chatty.fmu)
    fmi3grid         FMI 3.0, model exchange and co-simulation: a 2 x 3 lookup table
                     (2-D array parameter) and an Int32 parameter stages (Fmi3Grid.fmu)

Discrete design variables (tests/test_discrete.py):

    gearbox          FMI 2.0, model exchange and co-simulation: a loss set by an Integer
                     (gears), a Boolean (overdrive) and an Enumeration (shift) parameter
                     and a Real k, reached by the output y through a lag (Gearbox.fmu)

Deliberately broken variants for the error tests:

    oscillator_me    the oscillator with its co-simulation interface removed
    oscillator_cs    the oscillator with its model-exchange interface removed
    oscillator_win   the oscillator with a Windows binary only

Builds are cached under $CODESIGN_CACHE/test-fmus (default
~/.cache/codesign) by a hash of the sources, this script and the FMI
headers.
"""
from __future__ import annotations

import argparse
import fcntl
import hashlib
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile

HERE = pathlib.Path(__file__).resolve().parent

#: variant -> (source folder, model identifier, interfaces kept, platform folder of a foreign binary)
VARIANTS = {
    "oscillator": ("oscillator", "Oscillator", ("ModelExchange", "CoSimulation"), None),
    "oscillator_me": ("oscillator", "Oscillator", ("ModelExchange",), None),
    "oscillator_cs": ("oscillator", "Oscillator", ("CoSimulation",), None),
    "oscillator_win": ("oscillator", "Oscillator", ("ModelExchange", "CoSimulation"), "win64"),
    "statespace3": ("statespace3", "StateSpace3", ("ModelExchange", "CoSimulation"), None),
    "decay": ("decay", "Decay", ("ModelExchange", "CoSimulation"), None),
    "events": ("events", "Events", ("ModelExchange",), None),
    "rigid": ("rigid", "Rigid", ("CoSimulation",), None),
    "discard": ("discard", "Discard", ("CoSimulation",), None),
    "chatty": ("chatty", "Chatty", ("CoSimulation",), None),
    "fmi3grid": ("fmi3grid", "Fmi3Grid", ("ModelExchange", "CoSimulation"), None),
    "gearbox": ("gearbox", "Gearbox", ("ModelExchange", "CoSimulation"), None),
}

#: the FMI 2.0 skeleton compiled with every source folder that includes its header
SKELETON = "fmi2model"


def _headers():
    from codesign.fmubuild import fmi_include_dir

    return fmi_include_dir()


def _cache_root():
    from codesign.fmubuild import cache_root

    return cache_root() / "test-fmus"


def _source_folders(folder):
    """The variant's folder, and the skeleton's if its C includes it."""
    uses_skeleton = any(f'#include "{SKELETON}.h"' in c.read_text() for c in (HERE / folder).glob("*.c"))
    return [HERE / folder] + ([HERE / SKELETON] if uses_skeleton else [])


def _digest(variant):
    folder, *_ = VARIANTS[variant]
    h = hashlib.sha256(variant.encode())
    for path in sorted(p for src in _source_folders(folder) for p in src.iterdir()):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    h.update(pathlib.Path(__file__).read_bytes())
    for header in sorted(_headers().glob("fmi[23]*.h")):
        h.update(header.read_bytes())
    return h.hexdigest()[:16]


def _model_description(text, interfaces):
    for kind in ("ModelExchange", "CoSimulation"):
        if kind not in interfaces:
            text = re.sub(rf"\s*<{kind}\b[^>]*/>", "", text, flags=re.S)
    return text


def build(variant: str = "oscillator", out=None) -> pathlib.Path:
    """Builds (or takes from the cache) a test FMU; returns its path (``out``
    if given: a file, or a folder to put it in)."""
    folder, model, interfaces, foreign = VARIANTS[variant]
    src = HERE / folder
    md_text = (src / "modelDescription.xml").read_text()
    fmi3 = 'fmiVersion="3.0"' in md_text
    target_dir = _cache_root() / f"{variant}-{_digest(variant)}"
    fmu = target_dir / f"{model}.fmu"
    target_dir.parent.mkdir(parents=True, exist_ok=True)
    with open(target_dir.parent / f".{variant}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not fmu.is_file():
            gcc = shutil.which("gcc") or shutil.which("cc")
            if gcc is None:
                raise RuntimeError("no C compiler: apt-get install gcc")
            with tempfile.TemporaryDirectory(prefix="codesign-testfmu-") as tmp:
                lib = pathlib.Path(tmp) / f"{model}.so"
                folders = _source_folders(folder)
                sources = sorted(c for f in folders for c in f.glob("*.c"))
                cmd = [gcc, "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-std=c99", f"-I{_headers()}",
                       *(f"-I{f}" for f in folders), *map(str, sources), "-o", str(lib), "-lm"]
                proc = subprocess.run(cmd, capture_output=True, text=True)
                if proc.returncode != 0:
                    raise RuntimeError(f"gcc failed: {' '.join(cmd)}\n{proc.stderr}")
                platform = foreign or ("x86_64-linux" if fmi3 else "linux64")
                suffix = ".dll" if foreign == "win64" else ".so"
                staging = pathlib.Path(tmp) / "out.fmu"
                with zipfile.ZipFile(staging, "w", zipfile.ZIP_DEFLATED) as zf:
                    zf.writestr("modelDescription.xml", _model_description(md_text, interfaces))
                    zf.write(lib, f"binaries/{platform}/{model}{suffix}")
                    for source in sorted(p for f in folders for p in f.glob("*.[ch]")):
                        zf.write(source, f"documentation/sources/{source.name}")
                target_dir.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(staging, fmu.with_suffix(".tmp"))
                fmu.with_suffix(".tmp").replace(fmu)
    from codesign.fmubuild import deliver

    return deliver(fmu, out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variant", nargs="?", default="oscillator", choices=sorted(VARIANTS))
    parser.add_argument("--out", help="copy the FMU to this file or folder")
    args = parser.parse_args(argv)
    print(build(args.variant, args.out))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent.parent))
    sys.exit(main())
