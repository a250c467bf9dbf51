"""Build the bundled FMUs (fmus/<name>) with CMake, cached by a hash of
their sources.

The sources are codesign's package data (:mod:`codesign.bundled`: fmus/ of
the repository, installed as codesign.bundled.fmus), so a wheel builds
from the same files as a checkout.  The cache lives in $CODESIGN_CACHE
(default ~/.cache/codesign); each build is keyed by the SHA-256 of every
source file (relative names and contents), the FMI headers and the
platform, so editing a source rebuilds and nothing else does, and an
installed copy finds the builds of a checkout of the same sources.
Concurrent builds (parallel workers, test sessions) wait on a file lock.

A name is a folder under fmus/ or one of the BUILDS variants: "bat3" is the
FMI 3.0 build (BAT3.fmu) of the sources in fmus/bat.
"""
from __future__ import annotations

import fcntl
import glob
import hashlib
import logging
import os
import pathlib
import platform
import shutil
import subprocess
import tempfile
from dataclasses import dataclass

from .bundled import fmu_sources
from .errors import ToolchainError

__all__ = ["bundled_fmu_dir", "fmi_include_dir", "source_hash", "build_fmu", "check_toolchain", "deliver",
           "find_compiler", "cache_root"]

log = logging.getLogger(__name__)

# what a build reads; pyproject.toml ships the same files as codesign.bundled.fmus package data
SOURCE_PATTERNS = ("CMakeLists.txt", "*.cmake", "modelDescription.xml", "modelDescription3.xml", "src/*",
                   "documentation/**/*")
SUNDIALS_LIBS = ("cvode", "nvecserial", "sunlinsoldense", "sunmatrixdense")
INSTALL_HINT = {
    "cmake": "apt-get install cmake (or pip install cmake)",
    "compiler": "apt-get install gcc",
    "sundials": "apt-get install libsundials-dev",
}


@dataclass(frozen=True)
class Build:
    """One FMU built from a folder under fmus/."""
    folder: str   # sources under fmus/
    model: str    # <model>.fmu, the file the CMake target writes
    target: str   # CMake target that packages it


# names that are not plain folders; any other name is fmus/<name>, target fmu
BUILDS = {
    "bat": Build("bat", "BAT", "fmu"),
    "bat3": Build("bat", "BAT3", "fmu3"),   # FMI 3.0 co-simulation, same sources
}


def _build_spec(name: str) -> Build:
    return BUILDS.get(name, Build(name, name, "fmu"))


def bundled_fmu_dir(name: str = "bat") -> pathlib.Path:
    """Source folder of a bundled FMU (of a BUILDS variant: its folder)."""
    return fmu_sources(_build_spec(name).folder)


def fmi_include_dir() -> pathlib.Path:
    """The FMI 2.0/3.0 headers shipped with fmpy."""
    import fmpy

    path = pathlib.Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise ToolchainError(f"FMI headers not found in {path}: reinstall fmpy (pip install --force-reinstall fmpy)")
    return path


def _source_files(src: pathlib.Path):
    files = set()
    for pattern in SOURCE_PATTERNS:
        files.update(p for p in src.glob(pattern) if p.is_file())
    return sorted(files)


def source_hash(src: pathlib.Path) -> str:
    """SHA-256 over the FMU sources, the FMI headers and the platform."""
    digest = hashlib.sha256()
    for path in _source_files(src):
        digest.update(str(path.relative_to(src)).encode())
        digest.update(path.read_bytes())
    for header in sorted(fmi_include_dir().glob("fmi[23]*.h")):
        digest.update(header.read_bytes())
    digest.update(f"{platform.system()}-{platform.machine()}".encode())
    return digest.hexdigest()[:16]


def find_compiler():
    """The C compiler: $CC, cc, gcc or clang (the first on PATH), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _sundials_found():
    dirs = ["/usr/lib", "/usr/local/lib", "/usr/lib64"] + glob.glob("/usr/lib/*-linux-gnu")
    have = lambda lib: any(pathlib.Path(d, f"libsundials_{lib}.a").is_file() for d in dirs)  # noqa: E731
    header = any(pathlib.Path(d, "cvode", "cvode.h").is_file() for d in ("/usr/include", "/usr/local/include"))
    return header and all(have(lib) for lib in SUNDIALS_LIBS)


def check_toolchain():
    """Raises ToolchainError naming every missing tool and how to install it."""
    missing = []
    if not shutil.which("cmake"):
        missing.append(("CMake", INSTALL_HINT["cmake"]))
    if not find_compiler():
        missing.append(("a C compiler", INSTALL_HINT["compiler"]))
    if not _sundials_found():
        missing.append(("SUNDIALS CVODE static libraries and headers", INSTALL_HINT["sundials"]))
    if missing:
        lines = [f"  - {what}: {how}" for what, how in missing]
        raise ToolchainError("cannot build the FMU, missing:\n" + "\n".join(lines))


def cache_root() -> pathlib.Path:
    return pathlib.Path(os.environ.get("CODESIGN_CACHE", pathlib.Path.home() / ".cache" / "codesign"))


def build_fmu(name: str = "bat", out: str | os.PathLike | None = None, force: bool = False) -> pathlib.Path:
    """Builds (or takes from the cache) the bundled FMU and returns its path.

    Parameters
    ----------
    name : str
        Folder under fmus/, or a BUILDS variant ("bat3": the FMI 3.0 BAT3.fmu).
    out : path, optional
        Also copy the FMU there (a file path, or a folder to put <Model>.fmu in).
    force : bool
        Rebuild even when the cache holds this source hash.
    """
    spec = _build_spec(name)
    src = bundled_fmu_dir(name)
    key = source_hash(src)
    target_dir = cache_root() / "fmus" / f"{name}-{key}"
    fmu = target_dir / f"{spec.model}.fmu"
    target_dir.parent.mkdir(parents=True, exist_ok=True)
    with open(target_dir.parent / f".{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if force or not fmu.is_file():
            _build(src, target_dir, spec.model, spec.target)
        else:
            log.info("using cached %s", fmu)
    return deliver(fmu, out)


def deliver(fmu: pathlib.Path, out=None) -> pathlib.Path:
    """A built FMU where the caller wants it: ``fmu`` itself (the cache) for
    ``out`` None, else a copy at ``out`` (a file, or a folder to put it in)."""
    if out is None:
        return fmu
    dest = pathlib.Path(out)
    if dest.is_dir():
        dest = dest / fmu.name
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(fmu, dest)
    return dest.resolve()


def _build(src: pathlib.Path, target_dir: pathlib.Path, model: str, target: str = "fmu"):
    check_toolchain()
    with tempfile.TemporaryDirectory(prefix="codesign-build-") as tmp:
        configure = ["cmake", "-S", str(src), "-B", tmp, f"-DFMI_INCLUDE_DIR={fmi_include_dir()}",
                     "-DCMAKE_BUILD_TYPE=Release"]
        compiler = find_compiler()
        if compiler:
            configure.append(f"-DCMAKE_C_COMPILER={compiler}")
        for cmd in (configure, ["cmake", "--build", tmp, "--target", target, "--parallel", "2"]):
            log.info("running %s", " ".join(cmd))
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-25:])
                raise ToolchainError(f"FMU build failed at: {' '.join(cmd)}\n{tail}")
        staging = target_dir.with_name(target_dir.name + ".tmp")
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        shutil.copyfile(pathlib.Path(tmp) / f"{model}.fmu", staging / f"{model}.fmu")
        shutil.rmtree(target_dir, ignore_errors=True)
        staging.rename(target_dir)
