"""An FMU as a plant: ``reset(params)``, ``step(dt, inputs)``, ``close()``:
the module that extracts, instantiates and steps an FMU through fmpy.  What
the FMU declares (its variables, names, units, interfaces and binaries) is
read beforehand, without loading it, by :mod:`codesign.modeldesc`.

FMI 2.0 and FMI 3.0 FMUs are supported, through either interface:

* co-simulation: each step makes one set, one doStep and one get call on
  the raw library functions (fmi2SetReal/fmi2DoStep/fmi2GetReal, or
  fmi3SetFloat64/fmi3DoStep/fmi3GetFloat64) through preallocated ctypes
  buffers; for FMI 2.0 all three in one call of the compiled step of
  :mod:`codesign.stepper` where it can be built;
* model exchange: the FMU's equations are integrated by SUNDIALS CVODE
  (fmpy's bindings, :class:`fmpy.sundials.CVodeSolver`), restarted at each
  communication point (the inputs are held over the step) and after every
  event; state events (event indicators), time events (nextEventTime) and
  step events (fmi2CompletedIntegratorStep) are handled as fmpy's own
  simulate_fmu does.

Names are resolved once (:meth:`codesign.modeldesc.FMUDescription.resolve`):
a name may be the FMU's, an element of an FMI 3.0 array (``A[2,1]``,
1-based, row-major) or a codesign name mapped to either (``name_map``);
values pass the unit conversion of :mod:`codesign.units` (none for the
bundled BAT, whose units are SI).  Every FMI status check of the
co-simulation hot path goes through :func:`FMUPlant._check`, which turns a
failed call into a :class:`~codesign.errors.SimulationError` carrying the
function, status, last successful time and the FMU's log lines.
"""
from __future__ import annotations

import collections
import contextlib
import ctypes
import functools
import itertools
import logging
import math
import os
import pathlib
import shutil
import tempfile
import weakref
import zipfile
from typing import Mapping, Sequence

import numpy as np

from . import stepper
from .errors import FMUError, SimulationError
from .modeldesc import FLOAT64_TYPES, FLOAT_TYPES, INTEGER_TYPES, VariableRef, describe_fmu

__all__ = ["FMUPlant"]

log = logging.getLogger(__name__)

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
FMI2_LAST_SUCCESSFUL_TIME = 2
ME_TOLERANCE = 1e-8  # default relative tolerance of CVODE over a model-exchange FMU

# Parameter types reset() sets, and the fmpy setter of each (FMI 2.0 sets enumerations as Integer,
# FMI 3.0 as Int64); the floating-point ones first, as they always were
_DISCRETE_TYPES = INTEGER_TYPES + ("Boolean", "Enumeration")
_SETTABLE_TYPES = FLOAT_TYPES + _DISCRETE_TYPES
_FMI2_SETTERS = (("setReal", ("Real",)), ("setInteger", ("Integer", "Enumeration")), ("setBoolean", ("Boolean",)))
_FMI3_SETTERS = (("setFloat32", ("Float32",)), ("setFloat64", ("Float64",)),
                 *((f"set{t}", (t, "Enumeration") if t == "Int64" else (t,)) for t in INTEGER_TYPES),
                 ("setBoolean", ("Boolean",)))


# -- the FMI 2.0 logger ------------------------------------------------------
#
# fmpy's logging proxy (fmpy.logging.addLoggerProxy) formats the FMU's
# printf-style messages in C and passes them on to ONE logger held in a
# static variable of its library: every addLoggerProxy call replaces it for
# every FMU in the process.  So every FMI 2.0 plant installs the same
# dispatcher, created once and never freed, and tells its instance apart by
# the componentEnvironment it gives fmi2Instantiate (the FMU passes it back
# with every message).
_FMI2_PLANTS = weakref.WeakValueDictionary()  # componentEnvironment -> FMUPlant
_FMI2_KEYS = itertools.count(1)
_fmi2_dispatcher = None  # the ctypes logger behind fmpy's proxy


def _fmi2_log(env, instance_name, status, category, message):
    """fmi2CallbackLogger of every FMI 2.0 plant: the message to the plant
    whose instance sent it (anything else to fmpy's printing logger, as if
    codesign had not replaced it)."""
    try:
        plant = _FMI2_PLANTS.get(env) if env else None
        if plant is not None:
            plant._log_line(status, category, message)
        else:
            from fmpy.fmi1 import printLogMessage

            printLogMessage(env, instance_name, status, category, message)
    except Exception:  # pragma: no cover - never raise into the FMU
        log.debug("FMU log message lost", exc_info=True)


EXTRACTION_PREFIX = "codesign-fmu-"
#: the most an FMU's needed members may unpack to (CODESIGN_MAX_FMU_BYTES overrides it)
MAX_EXTRACTED_BYTES = 2 << 30


def extract_needed(fmu_path, folder, fmi_version):
    """Unpacks what instantiating the FMU needs into ``folder``: its
    modelDescription.xml, the binaries of this platform and resources/
    (not the sources, documentation or other platforms' binaries), up to
    MAX_EXTRACTED_BYTES, and no member outside the folder."""
    from fmpy import platform, platform_tuple

    here = f"binaries/{platform_tuple if fmi_version == 3 else platform}/"
    limit = int(os.environ.get("CODESIGN_MAX_FMU_BYTES", MAX_EXTRACTED_BYTES))
    root = pathlib.Path(folder).resolve()
    try:
        with zipfile.ZipFile(fmu_path) as zf:
            members = [m for m in zf.infolist() if not m.is_dir() and (
                m.filename == "modelDescription.xml" or m.filename.startswith((here, "resources/")))]
            total = sum(m.file_size for m in members)
            if total > limit:
                raise FMUError(f"{fmu_path}: the files it needs unpack to {total / 1e6:.0f} MB, more than the "
                               f"{limit / 1e6:.0f} MB allowed (set CODESIGN_MAX_FMU_BYTES to allow more)")
            for m in members:
                if not (root / m.filename).resolve().is_relative_to(root):
                    raise FMUError(f"{fmu_path}: member {m.filename!r} would unpack outside its folder")
                zf.extract(m, root)
    except (zipfile.BadZipFile, OSError) as exc:
        raise FMUError(f"{fmu_path}: cannot be unpacked ({exc})") from None


def remove_stale_extractions():
    """Removes the extraction folders of this user's processes that have
    ended (killed studies leave theirs behind), once per process."""
    if _CLEANED:
        return
    _CLEANED.append(True)
    for folder in pathlib.Path(tempfile.gettempdir()).glob(f"{EXTRACTION_PREFIX}*-*"):
        pid = folder.name[len(EXTRACTION_PREFIX):].split("-", 1)[0]
        try:
            if not pid.isdigit() or folder.is_symlink() or folder.stat().st_uid != os.getuid():
                continue
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(folder, ignore_errors=True)
        except OSError:  # alive under another user, or gone meanwhile
            continue


_CLEANED = []


def _fmi2_logger():
    """The dispatcher as a ctypes fmi2CallbackLogger (one for the process)."""
    global _fmi2_dispatcher
    if _fmi2_dispatcher is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _fmi2_dispatcher = fmi2CallbackLoggerTYPE(_fmi2_log)
    return _fmi2_dispatcher


def _install_fmi2_proxy(callbacks=None):
    """Points fmpy's proxy at the dispatcher (again: other code may have
    replaced it since, e.g. fmpy.simulate_fmu with a logger) and, given
    fmi2CallbackFunctions whose logger is the dispatcher, makes the proxy
    their logger.  False if fmpy has no proxy."""
    from fmpy.fmi2 import fmi2CallbackFunctions

    try:
        from fmpy.logging import addLoggerProxy
    except Exception:  # pragma: no cover - fmpy without its logging proxy
        return False
    if callbacks is None:
        callbacks = fmi2CallbackFunctions()  # a scratch copy: only the proxy's target changes
        callbacks.logger = _fmi2_logger()
    addLoggerProxy(ctypes.byref(callbacks))
    return True


def _discrete_value(fmi_type, value):
    """A study's (float) value of an integer, boolean or enumeration variable as its type: the nearest int,
    or bool(value)."""
    return bool(value) if fmi_type == "Boolean" else int(round(float(value)))


def _start_elements(info):
    """The start values of an FMI 3.0 array, row-major, as floats (0 where none is declared; a Boolean or
    Enumeration array's from the text as written)."""
    if info.start_values is not None:
        return info.start_values
    text = (info.declared_start or "").split() if info.type in ("Boolean", "Enumeration") else ()
    if len(text) in (1, info.size):
        values = [float(t in ("true", "1")) if info.type == "Boolean" else float(t) for t in text]
        return values * (info.size // len(values))
    return (0.0,) * info.size


class _NoInput:
    """fmpy's CVodeSolver calls input.apply(t) in its root function; the
    plant sets its inputs itself, once per communication step."""

    def apply(self, *args, **kwargs):
        pass


class FMUPlant:
    """An FMU stepped by the caller.

    Parameters
    ----------
    path : path-like
        The .fmu file.
    inputs, outputs : sequence of str
        Variables written before and read after every step, in this order:
        FMU names, FMI 3.0 array elements (``A[1,2]``) or keys of ``name_map``.
    instance_name : str
        FMI instance name (appears in the FMU's log).
    tolerance : float, optional
        Relative tolerance passed to fmi2SetupExperiment or
        fmi3EnterInitializationMode, and CVODE's (model exchange; default:
        ME_TOLERANCE, or the FMU's default experiment if that is tighter).
    log_lines : int
        How many of the FMU's most recent log lines to keep.
    interface : {'co_simulation', 'model_exchange'}, optional
        Default: co-simulation (model exchange when an integrator is given).
    integrator : {'cvode'}, optional
        The model-exchange integrator.
    name_map : mapping, optional
        codesign name -> FMU name (or array element).
    units : mapping, optional
        name -> typed unit of that variable (default: SI, angles in degrees;
        :func:`codesign.units.typed_unit`).  Values in and out of the plant
        are internal values (``factor * typed``).
    """

    def __init__(self, path, inputs: Sequence[str] = (), outputs: Sequence[str] = (), *,
                 instance_name: str = "plant", tolerance: float | None = None, log_lines: int = 200,
                 interface: str | None = None, integrator: str | None = None,
                 name_map: Mapping[str, str] | None = None, units: Mapping[str, str] | None = None):
        self.path = pathlib.Path(path)
        self.description = desc = describe_fmu(self.path)
        self.model_description = desc.model_description
        self.fmi_version = desc.fmi_version
        self.interface = desc.interface_for(interface, integrator)
        self.integrator = integrator or ("cvode" if self.interface == "model_exchange" else None)
        self.variables = desc.variables
        self.name_map = dict(name_map or {})
        self.units = dict(units or {})
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        self._in_refs = [self._io_ref(n, ("input",), "input") for n in self.input_names]
        self._out_refs = [self._io_ref(n, ("output", "local", "parameter", "calculatedParameter", "input",
                                           "independent"), "output") for n in self.output_names]
        self._in_vr, self._in_val, in_pos, self._in_fixed = self._buffers(self._in_refs)
        self._out_vr, self._out_val, out_pos, _ = self._buffers(self._out_refs)
        self._inputs = np.ctypeslib.as_array(self._in_val) if len(self._in_val) else np.zeros(0)
        self._outputs = np.ctypeslib.as_array(self._out_val) if len(self._out_val) else np.zeros(0)
        self._setup_conversions(in_pos, out_pos)
        self.tolerance = tolerance
        self.log = collections.deque(maxlen=log_lines)
        self.time = 0.0
        self._initialized = False
        self._fmu = None
        self._solver = None
        remove_stale_extractions()
        self._unzip_dir = tempfile.mkdtemp(prefix=f"{EXTRACTION_PREFIX}{os.getpid()}-")
        try:
            self._instantiate(instance_name)
        except BaseException:
            self.close()
            raise

    # -- set-up -------------------------------------------------------------

    def resolve(self, name: str) -> VariableRef:
        """A name (codesign, FMU or array element) resolved to the FMU's variable."""
        try:
            return self.description.resolve(name, self.name_map.get(name), self.units.get(name))
        except FMUError as exc:
            text = str(exc)
            if name in self.name_map and text.startswith(f"{self.path}: "):
                text = text + f" (mapped from {name!r})"
            raise FMUError(text if text.startswith(str(self.path)) else f"{self.path}: {text}") from None

    def _io_ref(self, name, causalities, role):
        ref = self.resolve(name)
        info = ref.info
        if info.type not in FLOAT64_TYPES:
            raise FMUError(f"{self.path}: {info.name} is of type {info.type}, expected "
                           f"{'Float64' if self.fmi_version == 3 else 'Real'}")
        if info.causality not in causalities:
            raise FMUError(f"{self.path}: {info.name} has causality {info.causality!r}; "
                           f"an {role} must have causality {' or '.join(causalities)}")
        if not ref.scalar:
            raise FMUError(f"{self.path}: {info.name} is an array of shape {'x'.join(map(str, info.shape))}; "
                           f"an {role} is a scalar or one element ({info.name}[1{',1' * (len(info.shape) - 1)}])")
        return ref

    def _buffers(self, refs):
        """Value references of one get/set call, its value buffer, each
        name's position in the buffer and the buffer's start values (FMI
        3.0 arrays are transferred whole; FMI 2.0 one value per name)."""
        if self.fmi_version == 2 or all(not r.info.shape for r in refs) and \
                len({r.info.value_reference for r in refs}) == len(refs):
            vrs = [r.info.value_reference for r in refs]
            positions = list(range(len(refs)))
            fixed = [r.info.start if r.info.start is not None else 0.0 for r in refs]
        else:
            order, offset, fixed = [], {}, []
            for r in refs:
                vr = r.info.value_reference
                if vr not in offset:
                    offset[vr] = len(fixed)
                    order.append(vr)
                    start = r.info.start_values if r.info.shape else (r.info.start,)
                    fixed.extend(0.0 if s is None else s for s in (start or (None,) * r.info.size))
            vrs = order
            positions = [offset[r.info.value_reference] + (r.index or 0) for r in refs]
        return ((ctypes.c_uint * len(vrs))(*vrs), (ctypes.c_double * len(fixed))(*fixed), positions,
                np.array(fixed, dtype=float))

    def _setup_conversions(self, in_pos, out_pos):
        """Scatter/gather and unit conversion of the inputs and outputs:
        none (the plain hot path) when every name fills its own buffer slot
        in order and every unit conversion is the identity."""
        in_plain = in_pos == list(range(len(self._inputs))) and all(r.unit.identity for r in self._in_refs)
        out_plain = out_pos == list(range(len(self._outputs))) and all(r.unit.identity for r in self._out_refs)
        self._in_pos = np.array(in_pos, dtype=int)
        self._out_pos = np.array(out_pos, dtype=int)
        self._in_scale = np.array([r.unit.scale for r in self._in_refs])
        self._in_shift = np.array([r.unit.shift for r in self._in_refs])
        self._out_scale = np.array([1.0 / r.unit.scale for r in self._out_refs])
        self._out_shift = np.array([-r.unit.shift / r.unit.scale for r in self._out_refs])
        self._converted = np.zeros(len(self._out_refs))
        self._plain_io = in_plain and out_plain
        if not self._plain_io:
            self.read = self._read_converted
        if self.interface == "model_exchange":
            self.step = self._step_me
        elif not self._plain_io:
            self.step = self._step_converted

    def _log_line(self, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        text = " | ".join(line.strip() for line in text.splitlines() if line.strip())  # one log line each
        cat = category.decode("utf-8", "replace") if category else ""
        self.log.append(f"[{_STATUS[status] if 0 <= status < 6 else status}] " + (f"{cat}: {text}" if cat else text))

    def _instantiate(self, instance_name):
        extract_needed(self.path, self._unzip_dir, self.fmi_version)
        cwd = os.getcwd()
        try:
            if self.fmi_version == 3:
                self._instantiate3(instance_name)
            else:
                self._instantiate2(instance_name)
        finally:
            with contextlib.suppress(OSError):  # fmpy changes into the binary's folder and, if loading fails, stays
                os.chdir(cwd)
        # the hot path: the library's functions without ctypes' argument conversion, their arguments bound
        # once; for FMI 2.0 co-simulation one compiled call per step if it can be
        c = ctypes.c_void_p(self._c)
        n_in, n_out = ctypes.c_size_t(len(self._in_vr)), ctypes.c_size_t(len(self._out_vr))
        v_in, v_out = ctypes.c_size_t(len(self._in_val)), ctypes.c_size_t(len(self._out_val))
        set_real, get_real = stepper.unconverted(self._set_real), stepper.unconverted(self._get_real)
        if self.fmi_version == 3:
            self._set_inputs = functools.partial(set_real, c, self._in_vr, n_in, self._in_val, v_in)
            self._get_outputs = functools.partial(get_real, c, self._out_vr, n_out, self._out_val, v_out)
        else:
            self._set_inputs = functools.partial(set_real, c, self._in_vr, n_in, self._in_val)
            self._get_outputs = functools.partial(get_real, c, self._out_vr, n_out, self._out_val)
        if self.interface == "co_simulation":
            self._do_step = functools.partial(stepper.unconverted(self._do_step), c)
            if self.fmi_version == 3:  # noSetFMUStatePriorToCurrentPoint true, then the outputs
                self._step_flags = (ctypes.c_bool(True), *self._step_outputs)
        self._fused = None
        if self.fmi_version == 2 and self.interface == "co_simulation" and self._plain_io:
            self._fused = stepper.bind_fmi2(self._fmu.dll, self._c, self._in_vr, self._in_val, self._out_vr,
                                            self._out_val)
            if self._fused is not None:
                self.step = self._step_fused

    def _element(self):
        md = self.model_description
        return md.modelExchange if self.interface == "model_exchange" else md.coSimulation

    def _instantiate2(self, instance_name):
        from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2CallbackFunctions, fmi2CallbackAllocateMemoryTYPE, \
            fmi2CallbackFreeMemoryTYPE
        from fmpy import calloc, free

        md = self.model_description
        cls = FMU2Model if self.interface == "model_exchange" else FMU2Slave
        self._fmu = self._load(cls, md, instance_name)

        # the FMU's messages reach this plant's log through the process's one
        # dispatcher, by this componentEnvironment (see _fmi2_log)
        self._log_key = next(_FMI2_KEYS)
        _FMI2_PLANTS[self._log_key] = self
        cb = fmi2CallbackFunctions()
        cb.logger = _fmi2_logger()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        cb.componentEnvironment = self._log_key
        _install_fmi2_proxy(cb)  # formats the FMU's printf-style messages
        self._callbacks = (cb,)  # the FMU keeps a pointer to them: keep them alive
        try:
            self._instantiate_logging_on_failure(lambda logging_on: self._fmu.instantiate(callbacks=cb,
                                                                                          loggingOn=logging_on))
        except Exception as exc:
            raise SimulationError(f"{self.path}: fmi2Instantiate failed: {self._log_tail()}",
                                  "fmi2Instantiate", 3, 0.0, self.log) from exc
        dll = self._fmu.dll
        self._c = self._fmu.component
        self._set_real, self._get_real = dll.fmi2SetReal, dll.fmi2GetReal
        self._do_step = dll.fmi2DoStep if self.interface == "co_simulation" else None
        self._set_name, self._get_name = "fmi2SetReal", "fmi2GetReal"

    def _instantiate3(self, instance_name):
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        md = self.model_description
        me = self.interface == "model_exchange"
        cls = FMU3Model if me else FMU3Slave
        self._fmu = self._load(cls, md, instance_name)

        def log_message(env, status, category, message):  # fmi3LogMessageCallback: the message is formatted
            self._log_line(status, category, message)

        self._callbacks = (log_message,)
        function = "fmi3InstantiateModelExchange" if me else "fmi3InstantiateCoSimulation"
        try:  # fmpy keeps the ctypes callback alive
            self._instantiate_logging_on_failure(lambda logging_on: self._fmu.instantiate(logMessage=log_message,
                                                                                          loggingOn=logging_on))
        except Exception as exc:
            raise SimulationError(f"{self.path}: {function} failed: {self._log_tail()}",
                                  function, 3, 0.0, self.log) from exc
        dll = self._fmu.dll
        self._c = self._fmu.component
        self._set_real, self._get_real = dll.fmi3SetFloat64, dll.fmi3GetFloat64
        self._do_step = None if me else dll.fmi3DoStep
        self._set_name, self._get_name = "fmi3SetFloat64", "fmi3GetFloat64"
        # fmi3DoStep's output arguments, passed by reference on every step
        self._event_handling_needed = ctypes.c_bool(False)
        self._terminate_simulation = ctypes.c_bool(False)
        self._early_return = ctypes.c_bool(False)
        self._last_successful_time = ctypes.c_double(0.0)
        self._step_outputs = tuple(ctypes.byref(x) for x in (self._event_handling_needed, self._terminate_simulation,
                                                             self._early_return, self._last_successful_time))

    def _load(self, cls, md, instance_name):
        """fmpy's FMU object, its shared library loaded (FMUError naming the binary when it cannot be)."""
        try:
            return cls(guid=md.guid, unzipDirectory=self._unzip_dir, modelIdentifier=self._element().modelIdentifier,
                       instanceName=instance_name)
        except Exception as exc:  # fmpy raises a bare Exception for a missing or unloadable library
            text = str(exc).replace(self._unzip_dir + os.sep, "")
            raise FMUError(f"{self.path}: its binary for this platform cannot be loaded ({text})") from None

    def _instantiate_logging_on_failure(self, instantiate):
        """Instantiates with logging off (the episodes' speed); if that fails
        without a word, once more with logging on, so the FMU says why (some
        exporters, PythonFMU among them, log nothing otherwise)."""
        try:
            instantiate(False)
        except Exception:
            if self.log:
                raise
            instantiate(True)

    def _log_tail(self, n=3):
        lines = list(self.log)[-n:]
        return " | ".join(lines) if lines else "(the FMU logged nothing)"

    def _check(self, function, status):
        if status > 1:
            t = self.time
            if function == "fmi3DoStep":
                t = self._last_successful_time.value
            elif function == "fmi2DoStep":
                try:
                    value = ctypes.c_double(t)
                    if self._fmu.dll.fmi2GetRealStatus(self._c, FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(value)) <= 1:
                        t = value.value
                except Exception:  # pragma: no cover - FMUs without status functions
                    pass
            label = _STATUS[status] if status < len(_STATUS) else str(status)
            raise SimulationError(f"{function} returned {label} at t = {t:.6g} s: {self._log_tail()}",
                                  function, status, t, self.log)

    def _parameter_refs(self, values: Mapping[str, object]):
        refs = []
        for name in values:
            refs.append(self.resolve(name))
        return refs

    def check_values(self, values: Mapping[str, float]):
        """Raises FMUError unless every name may be set before initialization
        and every value lies inside the declared [min, max].  Values are
        internal (for the BAT: SI); a whole FMI 3.0 array takes a sequence."""
        for ref, value in zip(self._parameter_refs(values), values.values()):
            info, name = ref.info, ref.name
            if not info.settable_before_init:
                raise FMUError(f"{self.path}: {name} ({info.causality}, {info.variability}) cannot be set")
            if info.type not in _SETTABLE_TYPES:
                raise FMUError(f"{self.path}: {name} is of type {info.type}; only floating-point, integer, "
                               "boolean and enumeration values are set")
            items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
            if ref.scalar and len(items) != 1 or not ref.scalar and len(items) != info.size:
                raise FMUError(f"{self.path}: {name} takes {1 if ref.scalar else info.size} values, "
                               f"got {len(items)}")
            for v in items:
                v = float(v)
                if info.type in _DISCRETE_TYPES and math.isfinite(v):
                    v = float(_discrete_value(info.type, v))  # the value the FMU gets
                f = ref.unit.to_fmu(v)
                if not math.isfinite(v):
                    raise FMUError(f"{self.path}: {name} = {v} is not finite")
                if (info.min is not None and f < info.min) or (info.max is not None and f > info.max):
                    u = ref.unit
                    lo = "-inf" if info.min is None else f"{u.from_internal(u.from_fmu(info.min)):g}"
                    hi = "inf" if info.max is None else f"{u.from_internal(u.from_fmu(info.max)):g}"
                    raise FMUError(f"{self.path}: {name} = {u.from_internal(v):g} is outside its declared range "
                                   f"[{lo}, {hi}] {u.name or ''}".rstrip())

    def _fmu_assignments(self, parameters: Mapping[str, object]):
        """{(type, value reference): list of FMU values}: whole arrays, with
        the elements not given at their start values; an integer, boolean or
        enumeration variable's values as its type (:func:`_discrete_value`)."""
        out = {}
        for ref, value in zip(self._parameter_refs(parameters), parameters.values()):
            info = ref.info
            key = (info.type, info.value_reference)
            if not info.shape:
                out[key] = [float(ref.fmu_value(float(value)))]
                continue
            current = out.get(key)
            if current is None:
                current = out[key] = list(_start_elements(info))
            if ref.index is None:
                current[:] = [float(v) for v in ref.fmu_value([float(v) for v in value])]
            else:
                current[ref.index] = float(ref.fmu_value(float(value)))
        for (typ, vr), values in out.items():
            if typ in _DISCRETE_TYPES:
                out[typ, vr] = [_discrete_value(typ, v) for v in values]
        return out

    # -- episode interface --------------------------------------------------

    def reset(self, parameters: Mapping[str, float] | None = None, start_time: float = 0.0,
              check_ranges: bool = True):
        """Returns the FMU to a fresh initial state with these parameter (and
        input start) values, without re-instantiating it.  Integer, Int*/UInt*,
        Boolean and Enumeration parameters are set by the call of their type
        (fmi2SetInteger, fmi2SetBoolean; fmi3SetInt32, fmi3SetInt64, ...,
        fmi3SetBoolean), their values rounded to an int or taken as bool(value).

        With ``check_ranges=False`` the declared min/max are left for the FMU
        itself to enforce (names and causalities are still checked).
        """
        parameters = dict(parameters or {})
        if check_ranges:
            self.check_values(parameters)
        else:
            self._parameter_refs(parameters)
        assignments = self._fmu_assignments(parameters)
        self.log.clear()
        if self.fmi_version == 2:
            _install_fmi2_proxy()  # in case other code took fmpy's proxy since
        fmu = self._fmu
        me = self.interface == "model_exchange"
        try:
            if self._initialized:
                fmu.reset()
            self._initialized = True
            if self.fmi_version == 3:
                fmu.enterInitializationMode(tolerance=self.tolerance, startTime=start_time)
            else:
                fmu.setupExperiment(tolerance=self.tolerance, startTime=start_time)
                fmu.enterInitializationMode()
            for method, types in _FMI3_SETTERS if self.fmi_version == 3 else _FMI2_SETTERS:
                keys = [key for key in assignments if key[0] in types]
                if keys:  # one call per FMI type: its value references, then every value (whole arrays)
                    getattr(fmu, method)([vr for _, vr in keys], [v for key in keys for v in assignments[key]])
            if len(self._inputs):
                self._inputs[:] = self._in_fixed  # FMI 3.0 arrays: the elements not driven keep their start
            fmu.exitInitializationMode()
            if me:
                self.time = start_time
                self._event_iteration(enter=False)
                fmu.enterContinuousTimeMode()
                self._start_integrator(start_time)
        except SimulationError:
            raise
        except Exception as exc:
            raise SimulationError(f"{self.path}: initialization failed: {exc}: {self._log_tail()}",
                                  getattr(exc, "function", "initialization"), getattr(exc, "status", 3),
                                  start_time, self.log) from exc
        self.time = start_time
        return self.read()

    def read(self) -> np.ndarray:
        """The outputs now (a view into the output buffer; copy to keep)."""
        if self.output_names:
            self._check(self._get_name, self._get_outputs())
        return self._outputs

    def input_derivatives(self, names: Sequence[str], order: int = 2):
        """A setter of the first ``order`` time derivatives of the inputs
        ``names`` (fmi2SetRealInputDerivatives), or None when this FMU holds
        its inputs over a step (FMI 3.0 has no input derivatives; model
        exchange here; or ``canInterpolateInputs`` is false).

        The setter takes the derivatives name by name, orders 1 to ``order``
        (per second and per second squared, in the inputs' units).  They hold
        from the current time until set again: the FMU interpolates
        u(t) = u + u' (t - t0) + u'' (t - t0)^2 / 2 from the time t0 of the
        value written last.
        """
        cs = self.model_description.coSimulation
        if self.fmi_version != 2 or self.interface != "co_simulation" or cs is None or not cs.canInterpolateInputs:
            return None
        refs = [self._io_ref(n, ("input",), "input") for n in names]
        n = len(refs) * order
        vrs = (ctypes.c_uint * n)(*[r.info.value_reference for r in refs for _ in range(order)])
        orders = (ctypes.c_int * n)(*[k for _ in refs for k in range(1, order + 1)])
        buffer = (ctypes.c_double * n)()
        view = np.ctypeslib.as_array(buffer)
        scale = np.repeat([r.unit.scale for r in refs], order)  # a derivative has no offset
        plain = bool(np.all(scale == 1.0))
        call = functools.partial(stepper.unconverted(self._fmu.dll.fmi2SetRealInputDerivatives),
                                 ctypes.c_void_p(self._c), vrs, ctypes.c_size_t(n), orders, buffer)
        check = self._check

        def set_derivatives(values):
            if not plain:
                np.multiply(values, scale, out=view)
            else:
                try:
                    buffer[:] = values  # a tuple or list straight into the ctypes buffer: cheaper than the view
                except (TypeError, ValueError):
                    view[:] = values
            check("fmi2SetRealInputDerivatives", call())

        return set_derivatives

    def step(self, dt: float, inputs=None) -> np.ndarray:
        """Sets the inputs, advances by dt and returns the outputs (a view into
        the output buffer, overwritten by the next step)."""
        if inputs is not None:
            self._fill_inputs(inputs)
            self._check(self._set_name, self._set_inputs())
        return self._do_step_and_read(dt)

    def _fill_inputs(self, inputs):
        try:
            self._in_val[:] = inputs  # straight into the ctypes buffer: cheaper than the array view
        except (TypeError, ValueError):  # numpy integers, a broadcast scalar
            self._inputs[:] = inputs

    def _step_fused(self, dt: float, inputs=None) -> np.ndarray:
        """step() in one call of the compiled step (codesign.stepper)."""
        if inputs is not None:
            self._fill_inputs(inputs)
        code = self._fused(self.time, dt, inputs is not None)
        if code:
            self._fused_failed(code, dt)
        self.time += dt
        return self._outputs

    def _fused_failed(self, code, dt):
        call, function, status = stepper.call_name(code)
        if call == stepper.NOT_FINITE:  # the step was made: the failure is at its end
            self.time += dt
            self._not_finite(self._outputs, dt)  # raises
        self._check(function, status)

    def _do_step_and_read(self, dt):
        """One co-simulation step from self.time, then the outputs (checked finite)."""
        if self.fmi_version == 3:
            self._last_successful_time.value = self.time  # in case the FMU leaves it unset
            status = self._do_step(ctypes.c_double(self.time), ctypes.c_double(dt), *self._step_flags)
            self._check("fmi3DoStep", status)
            if self._terminate_simulation.value or self._early_return.value:
                self._fmi3_ended(status, dt)
        else:
            self._check("fmi2DoStep", self._do_step(ctypes.c_double(self.time), ctypes.c_double(dt), 1))
        self.time += dt
        out = self.read()
        if not math.isfinite(sum(out.tolist())):  # a sum of floats is finite when all are (cheap per step)
            self._not_finite(out, dt)
        return out

    def _fmi3_ended(self, status, dt):
        """fmi3DoStep returned ok or warning but ended the simulation
        (terminateSimulation) or the step (earlyReturn, which this plant
        never allows): a SimulationError at the last successful time."""
        t = self._last_successful_time.value
        what = ("asked to terminate the simulation" if self._terminate_simulation.value else
                f"returned early from the step to {self.time + dt:.6g} s (early return is not allowed)")
        raise SimulationError(f"fmi3DoStep {what} at t = {t:.6g} s: {self._log_tail()}", "fmi3DoStep", status, t,
                              self.log)

    def _not_finite(self, out, dt):
        bad = [n for n, v in zip(self.output_names, out) if not math.isfinite(v)]
        if not bad:  # finite values whose sum overflowed
            return
        raise SimulationError(f"outputs stopped being finite at t = {self.time:.6g} s: {', '.join(bad)}",
                              "outputs", 0, self.time - dt, self.log)

    # -- inputs and outputs through names, arrays and units ------------------

    def _write_inputs(self, inputs):
        if self._plain_io:
            self._inputs[:] = inputs
        else:
            self._inputs[self._in_pos] = np.asarray(inputs, dtype=float) * self._in_scale + self._in_shift
        self._check(self._set_name, self._set_inputs())

    def _read_converted(self) -> np.ndarray:
        """The outputs in internal units, gathered from whole FMI 3.0 arrays."""
        if self.output_names:
            self._check(self._get_name, self._get_outputs())
            np.multiply(self._outputs[self._out_pos], self._out_scale, out=self._converted)
            self._converted += self._out_shift
        return self._converted

    def _step_converted(self, dt: float, inputs=None) -> np.ndarray:
        """step() for plants whose names need arrays or unit conversions."""
        if inputs is not None:
            self._write_inputs(inputs)
        return self._do_step_and_read(dt)

    # -- model exchange -------------------------------------------------------

    def _start_integrator(self, start_time):
        """CVODE over the FMU's states (created once, re-initialised per episode)."""
        md = self.model_description
        if self._solver is None:
            from fmpy.sundials import CVodeSolver

            tol = self.tolerance
            if tol is None:  # the integrator restarts at every sample: tighter than a whole-run default
                dflt = md.defaultExperiment
                tol = min(float(dflt.tolerance) if dflt is not None and dflt.tolerance else 1.0, ME_TOLERANCE)
            self._rtol = tol
            p = "fmi3" if self.fmi_version == 3 else "fmi2"
            raw = self._raw_me_call
            self._solver = CVodeSolver(
                nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
                get_x=raw(f"{p}GetContinuousStates"), set_x=raw(f"{p}SetContinuousStates"),
                get_dx=raw("fmi3GetContinuousStateDerivatives" if p == "fmi3" else "fmi2GetDerivatives"),
                get_z=raw(f"{p}GetEventIndicators"), get_nominals=raw(f"{p}GetNominalsOfContinuousStates"),
                set_time=raw(f"{p}SetTime"), input=_NoInput(), startTime=start_time, relativeTolerance=tol,
                maxNumSteps=5000)
            self._needs_completed = bool(self._element().needsCompletedIntegratorStep)
            self._discrete_inputs = any(r.info.variability == "discrete" for r in self._in_refs)
        else:
            self._solver.reset(start_time)

    def _raw_me_call(self, name):
        """A model-exchange function for CVODE's callbacks: the library call
        with the instance bound, its status checked (fmpy's wrappers do the
        same with more Python per call; CVODE calls these tens of times per
        sample)."""
        function, c = getattr(self._fmu.dll, name), self._c

        def call(*args):
            status = function(c, *args)
            if status > 1:
                raise SimulationError(f"{name} returned {_STATUS[status] if status < 6 else status}: "
                                      f"{self._log_tail()}", name, status, self.time, self.log)
        return call

    def _event_iteration(self, enter=True):
        """Event mode until the discrete states settle (fmi2NewDiscreteStates /
        fmi3UpdateDiscreteStates); remembers the next time event."""
        fmu = self._fmu
        if enter:
            fmu.enterEventMode()
        update = fmu.updateDiscreteStates if self.fmi_version == 3 else fmu.newDiscreteStates
        needed, rounds = True, 0
        while needed:
            needed, terminate, _, _, next_defined, next_time = update()
            rounds += 1
            if terminate:
                raise SimulationError(f"the FMU requested termination at t = {self.time:.6g} s: {self._log_tail()}",
                                      "fmi2NewDiscreteStates" if self.fmi_version == 2 else "fmi3UpdateDiscreteStates",
                                      0, self.time, self.log)
            if rounds > 1000:
                raise SimulationError(f"event iteration did not settle at t = {self.time:.6g} s",
                                      "event iteration", 3, self.time, self.log)
        self._next_event = float(next_time) if next_defined else None

    def _step_me(self, dt: float, inputs=None) -> np.ndarray:
        """One communication step of a model-exchange FMU: inputs held over
        [t, t + dt], CVODE from t to t + dt stopping at time events, state
        events and step events, each followed by an event iteration and a
        restart of the integrator."""
        fmu, solver = self._fmu, self._solver
        t = self.time
        t_end = t + dt
        eps = 1e-12 * max(1.0, abs(t_end))
        try:
            if inputs is not None:
                if self._discrete_inputs:
                    fmu.enterEventMode()
                    self._write_inputs(inputs)
                    self._event_iteration(enter=False)
                    fmu.enterContinuousTimeMode()
                else:
                    self._write_inputs(inputs)
            solver.reset(t)  # the inputs jumped: restart from the current state
            while t < t_end - eps:
                t_next = t_end
                if self._next_event is not None and t - eps < self._next_event < t_end - eps:
                    t_next = self._next_event
                state_event, _, t = solver.step(t, t_next)
                fmu.setTime(t)
                self.time = t
                step_event = False
                if self._needs_completed:
                    step_event, terminate = fmu.completedIntegratorStep()
                    if terminate:
                        raise SimulationError(f"the FMU requested termination at t = {t:.6g} s: {self._log_tail()}",
                                              "completedIntegratorStep", 0, t, self.log)
                time_event = self._next_event is not None and abs(t - self._next_event) <= eps + 1e-9 * dt
                if state_event or time_event or step_event:
                    self._event_iteration()
                    fmu.enterContinuousTimeMode()
                    solver.reset(t)
        except SimulationError:
            raise
        except Exception as exc:
            function = getattr(exc, "function", None) or "CVode"
            status = getattr(exc, "status", 3)
            raise SimulationError(f"{function} failed at t = {t:.6g} s: {exc}: {self._log_tail()}",
                                  function, status, t, self.log) from exc
        self.time = t_end
        out = self.read()
        if not np.all(np.isfinite(out)):
            self._not_finite(out, dt)
        return out

    # -- other access -------------------------------------------------------

    def get(self, names: Sequence[str]) -> np.ndarray:
        """Any Real (FMI 3: Float64 or Float32) scalars or array elements by
        name, in internal units (slow path, for set-up and reports)."""
        refs = [self.resolve(n) for n in names]
        other = [r.name for r in refs if r.info.type not in FLOAT_TYPES]
        if other:
            raise FMUError(f"{self.path}: {', '.join(other)} not of type "
                           f"{'Float64 or Float32' if self.fmi_version == 3 else 'Real'}")
        values = np.empty(len(refs))
        if self.fmi_version == 2:
            values[:] = self._fmu.getReal([r.info.value_reference for r in refs])
        else:
            for i, r in enumerate(refs):
                getter = self._fmu.getFloat64 if r.info.type == "Float64" else self._fmu.getFloat32
                whole = getter([r.info.value_reference], r.info.size)
                values[i] = whole[r.index or 0]
        return np.array([r.unit.from_fmu(v) for r, v in zip(refs, values)])

    def _state_function(self, verb):
        """fmpy's get/set/free of an FMU state: ...FMUstate in FMI 2.0, ...FMUState in FMI 3.0."""
        return getattr(self._fmu, f"{verb}FMU{'State' if self.fmi_version == 3 else 'state'}")

    def save_state(self):
        """An opaque FMU state (requires canGetAndSetFMUstate / canGetAndSetFMUState)."""
        return self._state_function("get")()

    def restore_state(self, state):
        self._state_function("set")(state)

    def free_state(self, state):
        self._state_function("free")(state)

    def close(self):
        """Frees the instance and removes the extracted files."""
        self._solver = None
        if self._fmu is not None:
            try:
                self._fmu.freeInstance()
            except Exception:  # pragma: no cover - best effort during clean-up
                log.debug("freeInstance failed", exc_info=True)
            self._fmu = None
        key = getattr(self, "_log_key", None)
        if key is not None:
            _FMI2_PLANTS.pop(key, None)
        shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        if getattr(self, "_fmu", None) is not None or os.path.isdir(getattr(self, "_unzip_dir", "")):
            self.close()
