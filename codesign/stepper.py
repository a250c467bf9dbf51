"""The compiled co-simulation step: :file:`stepper.c`, built once per
machine with the system's C compiler into the codesign cache, makes one
FMI 2.0 step (inputs, fmi2DoStep, outputs, the finite check) in one call
from Python.

Through ctypes every call into the FMU costs about 1-2.5 us of Python
(argument conversion, the call itself), so a closed-loop step of four calls
(the input derivatives, inputs, step, outputs) paid 8-10 us on top of the
FMU's own work: 1.6-1.8x the FMU alone (bench/README.md, issue 16).  One
call instead of three leaves about 1 us; the input derivatives keep their
own call, so that the FMU's answer to them comes when they are set.

The library is optional.  Without a C compiler, on a platform other than
POSIX, or with ``CODESIGN_STEPPER=0`` in the environment, :func:`library`
returns None and :class:`codesign.plant.FMUPlant` makes the four calls
itself; both paths give the same results bit for bit.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import os
import pathlib
import subprocess
import tempfile

from .fmubuild import cache_root, find_compiler

__all__ = ["Fmi2Step", "library", "bind_fmi2", "call_name", "unconverted", "NOT_FINITE"]

log = logging.getLogger(__name__)

SOURCE = pathlib.Path(__file__).with_name("stepper.c")
ENABLE_VARIABLE = "CODESIGN_STEPPER"

# the calls as numbered in codesign_fmi2_step's return code (8 * call + FMI status)
CALL_NAMES = {1: "fmi2SetReal", 2: "fmi2DoStep", 3: "fmi2GetReal"}
NOT_FINITE = 4


class Fmi2Step(ctypes.Structure):
    """codesign_fmi2_step_t of stepper.c, field by field."""
    _fields_ = [
        ("component", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("input_refs", ctypes.POINTER(ctypes.c_uint)),
        ("n_inputs", ctypes.c_size_t),
        ("inputs", ctypes.POINTER(ctypes.c_double)),
        ("output_refs", ctypes.POINTER(ctypes.c_uint)),
        ("n_outputs", ctypes.c_size_t),
        ("outputs", ctypes.POINTER(ctypes.c_double)),
    ]


def call_name(code: int) -> tuple[int, str, int]:
    """(call number, FMI function name, FMI status) of a non-zero return code."""
    call, status = divmod(code, 8)
    return call, CALL_NAMES.get(call, "outputs"), status


def _library_path(compiler: str) -> pathlib.Path:
    digest = hashlib.sha256(SOURCE.read_bytes())
    digest.update(compiler.encode())
    digest.update(f"{os.uname().sysname}-{os.uname().machine}".encode())
    return cache_root() / "stepper" / digest.hexdigest()[:16] / "libcodesign_stepper.so"


def _build(compiler: str, target: pathlib.Path):
    """Compiles stepper.c to target, atomically (workers may build at the same time)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".build-", suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        proc = subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", tmp, str(SOURCE), "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise OSError(f"{compiler} failed: {(proc.stdout + proc.stderr).strip()[-500:]}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@functools.lru_cache(maxsize=None)
def library():
    """The loaded step library (its ``codesign_fmi2_step`` typed), or None
    when it is switched off or cannot be built here (logged once)."""
    if os.environ.get(ENABLE_VARIABLE, "1").strip().lower() in ("0", "false", "no", "off"):
        return None
    compiler = find_compiler() if os.name == "posix" else None
    if compiler is None:
        log.info("no C compiler: FMU steps are made through ctypes call by call")
        return None
    target = _library_path(compiler)
    try:
        if not target.is_file():
            _build(compiler, target)
        try:
            lib = ctypes.CDLL(str(target))
        except OSError:  # a damaged cache entry: built again, once
            _build(compiler, target)
            lib = ctypes.CDLL(str(target))
    except OSError as exc:
        log.warning("the compiled FMU step is not available (%s); stepping through ctypes call by call", exc)
        return None
    fn = lib.codesign_fmi2_step
    fn.argtypes = [ctypes.POINTER(Fmi2Step), ctypes.c_double, ctypes.c_double, ctypes.c_int]
    fn.restype = ctypes.c_int
    return lib


def _address(function) -> int:
    return ctypes.cast(function, ctypes.c_void_p).value


def unconverted(function):
    """A library function called without ctypes' argument conversion (about
    1.5 us less per call than through ``argtypes``): its arguments must be
    ctypes objects of the C types; it returns a C int."""
    return ctypes.CFUNCTYPE(ctypes.c_int)(_address(function))


def _uints(array):
    return ctypes.cast(array, ctypes.POINTER(ctypes.c_uint))


def _doubles(array):
    return ctypes.cast(array, ctypes.POINTER(ctypes.c_double))


def bind_fmi2(dll, component, input_refs, inputs, output_refs, outputs):
    """step(time, dt, set_inputs) -> code for one FMI 2.0 co-simulation
    instance and its ctypes buffers, or None without the library.  The
    buffers must outlive it."""
    lib = library()
    if lib is None:
        return None
    s = Fmi2Step()
    s.component = component
    s.set_real, s.get_real = _address(dll.fmi2SetReal), _address(dll.fmi2GetReal)
    s.do_step = _address(dll.fmi2DoStep)
    s.input_refs, s.n_inputs, s.inputs = _uints(input_refs), len(input_refs), _doubles(inputs)
    s.output_refs, s.n_outputs, s.outputs = _uints(output_refs), len(output_refs), _doubles(outputs)
    return functools.partial(lib.codesign_fmi2_step, ctypes.byref(s))
