"""A co-simulation FMU as a plant: ``reset(params)``, ``step(dt, inputs)``,
``close()``.  The only module that talks to fmpy.

FMI 2.0 and FMI 3.0 co-simulation FMUs are supported.  Names are resolved
once; each step makes one set, one doStep and one get call on the raw
library functions (fmi2SetReal/fmi2DoStep/fmi2GetReal, or
fmi3SetFloat64/fmi3DoStep/fmi3GetFloat64) through preallocated ctypes
buffers.  Every FMI status check goes through :func:`FMUPlant._check`, which
turns a failed call into a :class:`~codesign.errors.SimulationError`
carrying the function, status, last successful time (fmi2GetRealStatus, or
fmi3DoStep's lastSuccessfulTime argument) and the FMU's log lines.
"""
from __future__ import annotations

import collections
import ctypes
import functools
import logging
import math
import os
import pathlib
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .errors import FMUError, SimulationError

__all__ = ["VariableInfo", "FMUPlant", "read_variables"]

log = logging.getLogger(__name__)

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
FMI2_LAST_SUCCESSFUL_TIME = 2
FMI2_TERMINATED = 3
# Variable types a float64 buffer holds (FMI 2.0 Real, FMI 3.0 Float64) and
# the ones that can be set and read by name (also FMI 3.0 Float32).
FLOAT64_TYPES = ("Real", "Float64")
FLOAT_TYPES = FLOAT64_TYPES + ("Float32",)


@dataclass(frozen=True)
class VariableInfo:
    """One FMU variable as declared in modelDescription.xml."""
    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    initial: str | None
    start: float | None
    min: float | None
    max: float | None
    unit: str | None
    description: str

    @property
    def settable_before_init(self) -> bool:
        """Parameters and inputs that FMI 2.0 and 3.0 let the master set before exitInitializationMode."""
        if self.variability == "constant":
            return False
        if self.causality == "parameter":
            return self.variability in ("fixed", "tunable")
        return self.causality == "input" or (self.initial == "exact" and self.causality != "calculatedParameter")


def _open_model_description(path: pathlib.Path):
    from fmpy import read_model_description

    if not path.exists():
        raise FMUError(f"{path}: FMU not found")
    if not zipfile.is_zipfile(path):
        raise FMUError(f"{path}: not an FMU (not a zip archive)")
    try:
        return read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions for foreign archives
        raise FMUError(f"{path}: not a readable FMU: {exc}") from exc


def read_variables(path) -> dict[str, VariableInfo]:
    """The declared variables of an FMU, by name."""
    md = _open_model_description(pathlib.Path(path))
    return {v.name: _variable_info(md, v) for v in md.modelVariables}


def _variable_info(md, v) -> VariableInfo:
    unit = v.unit if v.unit else (v.declaredType.unit if v.declaredType is not None else None)

    def num(x):
        return None if x is None or x == "" else float(x)

    return VariableInfo(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial,
                        num(v.start) if v.type in ("Real", "Float64", "Float32", "Integer") else None,
                        num(v.min), num(v.max), unit, v.description or "")


class FMUPlant:
    """A co-simulation FMU stepped by the caller.

    Parameters
    ----------
    path : path-like
        The .fmu file.
    inputs, outputs : sequence of str
        Variables written before and read after every step, in this order.
    instance_name : str
        FMI instance name (appears in the FMU's log).
    tolerance : float, optional
        Relative tolerance passed to fmi2SetupExperiment or fmi3EnterInitializationMode.
    log_lines : int
        How many of the FMU's most recent log lines to keep.
    """

    def __init__(self, path, inputs: Sequence[str] = (), outputs: Sequence[str] = (), *,
                 instance_name: str = "plant", tolerance: float | None = None, log_lines: int = 200):
        from fmpy import platform, supported_platforms

        self.path = pathlib.Path(path)
        self.model_description = md = _open_model_description(self.path)
        if md.fmiVersion == "2.0":
            self.fmi_version = 2
        elif md.fmiVersion.startswith("3."):
            self.fmi_version = 3
        else:
            raise FMUError(f"{self.path}: FMI {md.fmiVersion} FMUs are not supported by this plant adapter "
                           "(FMI 2.0 and 3.0 co-simulation are)")
        if md.coSimulation is None:
            raise FMUError(f"{self.path}: the FMU has no co-simulation interface "
                           "(model exchange only)")
        platforms = supported_platforms(str(self.path))
        if platform not in platforms:
            raise FMUError(f"{self.path}: no binary for this platform ({platform}); "
                           f"the FMU has: {', '.join(platforms) or 'none'}")
        self.variables = {v.name: _variable_info(md, v) for v in md.modelVariables}
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        self._in_vr = self._real_refs(self.input_names, ("input",), "input")
        self._out_vr = self._real_refs(self.output_names, ("output", "local", "parameter", "calculatedParameter", "input",
                                                           "independent"), "output")
        self._in_val = (ctypes.c_double * len(self.input_names))()
        self._out_val = (ctypes.c_double * len(self.output_names))()
        self._inputs = np.ctypeslib.as_array(self._in_val) if self.input_names else np.zeros(0)
        self._outputs = np.ctypeslib.as_array(self._out_val) if self.output_names else np.zeros(0)
        self.tolerance = tolerance
        self.log = collections.deque(maxlen=log_lines)
        self.time = 0.0
        self._initialized = False
        self._fmu = None
        self._unzip_dir = tempfile.mkdtemp(prefix="codesign-fmu-")
        try:
            self._instantiate(instance_name)
        except BaseException:
            self.close()
            raise

    # -- set-up -------------------------------------------------------------

    def _real_refs(self, names, causalities, role):
        refs = []
        for name in names:
            info = self.variables.get(name)
            if info is None:
                raise FMUError(f"{self.path}: no variable named {name!r} (wanted as {role})")
            if info.type not in FLOAT64_TYPES:
                raise FMUError(f"{self.path}: {name} is of type {info.type}, expected "
                               f"{'Float64' if self.fmi_version == 3 else 'Real'}")
            if info.causality not in causalities:
                raise FMUError(f"{self.path}: {name} has causality {info.causality!r}; "
                               f"an {role} must have causality {' or '.join(causalities)}")
            refs.append(info.value_reference)
        return (ctypes.c_uint * len(refs))(*refs)

    def _log_line(self, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        self.log.append(f"[{_STATUS[status] if 0 <= status < 6 else status}] {cat}: {text}")

    def _instantiate(self, instance_name):
        from fmpy import extract

        extract(str(self.path), self._unzip_dir)
        if self.fmi_version == 3:
            self._instantiate3(instance_name)
        else:
            self._instantiate2(instance_name)
        # the hot path: raw library calls with their arguments bound once
        n_in, n_out = len(self._in_val), len(self._out_val)
        if self.fmi_version == 3:
            self._set_inputs = functools.partial(self._set_real, self._c, self._in_vr, n_in, self._in_val, n_in)
            self._get_outputs = functools.partial(self._get_real, self._c, self._out_vr, n_out, self._out_val, n_out)
        else:
            self._set_inputs = functools.partial(self._set_real, self._c, self._in_vr, n_in, self._in_val)
            self._get_outputs = functools.partial(self._get_real, self._c, self._out_vr, n_out, self._out_val)

    def _instantiate2(self, instance_name):
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
            fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
        from fmpy import calloc, free

        md = self.model_description
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip_dir,
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)

        def logger(env, name, status, category, message):
            self._log_line(status, category, message)

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(cb))  # formats the FMU's printf-style messages
        except Exception:  # pragma: no cover - fmpy without its logging proxy
            pass
        self._callbacks = (cb, logger)  # keep the ctypes callbacks alive
        try:
            self._fmu.instantiate(callbacks=cb)
        except Exception as exc:
            raise SimulationError(f"{self.path}: fmi2Instantiate failed: {self._log_tail()}",
                                  "fmi2Instantiate", 3, 0.0, self.log) from exc
        dll = self._fmu.dll
        self._c = self._fmu.component
        self._set_real, self._get_real, self._do_step = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
        self._set_name, self._get_name = "fmi2SetReal", "fmi2GetReal"

    def _instantiate3(self, instance_name):
        from fmpy.fmi3 import FMU3Slave

        md = self.model_description
        self._fmu = FMU3Slave(guid=md.guid, unzipDirectory=self._unzip_dir,
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)

        def log_message(env, status, category, message):  # fmi3LogMessageCallback: the message is formatted
            self._log_line(status, category, message)

        self._callbacks = (log_message,)
        try:
            self._fmu.instantiate(logMessage=log_message)  # fmpy keeps the ctypes callback alive
        except Exception as exc:
            raise SimulationError(f"{self.path}: fmi3InstantiateCoSimulation failed: {self._log_tail()}",
                                  "fmi3InstantiateCoSimulation", 3, 0.0, self.log) from exc
        dll = self._fmu.dll
        self._c = self._fmu.component
        self._set_real, self._get_real, self._do_step = dll.fmi3SetFloat64, dll.fmi3GetFloat64, dll.fmi3DoStep
        self._set_name, self._get_name = "fmi3SetFloat64", "fmi3GetFloat64"
        # fmi3DoStep's output arguments, passed by reference on every step
        self._event_handling_needed = ctypes.c_bool(False)
        self._terminate_simulation = ctypes.c_bool(False)
        self._early_return = ctypes.c_bool(False)
        self._last_successful_time = ctypes.c_double(0.0)
        self._step_outputs = tuple(ctypes.byref(x) for x in (self._event_handling_needed, self._terminate_simulation,
                                                             self._early_return, self._last_successful_time))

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

    def check_values(self, values: Mapping[str, float]):
        """Raises FMUError unless every name may be set before initialization
        and every value lies inside the declared [min, max]."""
        for name, value in values.items():
            info = self.variables.get(name)
            if info is None:
                raise FMUError(f"{self.path}: no variable named {name!r}")
            if not info.settable_before_init:
                raise FMUError(f"{self.path}: {name} ({info.causality}, {info.variability}) cannot be set")
            if info.type not in FLOAT_TYPES:
                raise FMUError(f"{self.path}: {name} is of type {info.type}; only "
                               f"{'Float64 and Float32' if self.fmi_version == 3 else 'Real'} values are set")
            value = float(value)
            if not math.isfinite(value):
                raise FMUError(f"{self.path}: {name} = {value} is not finite")
            if (info.min is not None and value < info.min) or (info.max is not None and value > info.max):
                raise FMUError(f"{self.path}: {name} = {value:g} is outside its declared range "
                               f"[{info.min:g}, {info.max:g}] {info.unit or ''}".rstrip())

    # -- episode interface --------------------------------------------------

    def reset(self, parameters: Mapping[str, float] | None = None, start_time: float = 0.0,
              check_ranges: bool = True):
        """Returns the FMU to a fresh initial state with these parameter (and
        input start) values, without re-instantiating it.

        With ``check_ranges=False`` the declared min/max are left for the FMU
        itself to enforce (names and causalities are still checked).
        """
        parameters = dict(parameters or {})
        if check_ranges:
            self.check_values(parameters)
        else:
            for name in parameters:
                if name not in self.variables:
                    raise FMUError(f"{self.path}: no variable named {name!r}")
        self.log.clear()
        fmu = self._fmu
        try:
            if self._initialized:
                fmu.reset()
            self._initialized = True
            if self.fmi_version == 3:
                fmu.enterInitializationMode(tolerance=self.tolerance, startTime=start_time)
                float32 = {n: v for n, v in parameters.items() if self.variables[n].type == "Float32"}
                float64 = {n: v for n, v in parameters.items() if n not in float32}
                if float32:
                    fmu.setFloat32([self.variables[n].value_reference for n in float32],
                                   [float(v) for v in float32.values()])
                if float64:
                    fmu.setFloat64([self.variables[n].value_reference for n in float64],
                                   [float(v) for v in float64.values()])
            else:
                fmu.setupExperiment(tolerance=self.tolerance, startTime=start_time)
                fmu.enterInitializationMode()
                if parameters:
                    refs = [self.variables[n].value_reference for n in parameters]
                    fmu.setReal(refs, [float(v) for v in parameters.values()])
            fmu.exitInitializationMode()
        except SimulationError:
            raise
        except Exception as exc:
            raise SimulationError(f"{self.path}: initialization failed: {self._log_tail()}",
                                  getattr(exc, "function", "initialization"), getattr(exc, "status", 3),
                                  start_time, self.log) from exc
        self.time = start_time
        return self.read()

    def read(self) -> np.ndarray:
        """The outputs now (a view into the output buffer; copy to keep)."""
        if self.output_names:
            self._check(self._get_name, self._get_outputs())
        return self._outputs

    def step(self, dt: float, inputs=None) -> np.ndarray:
        """Sets the inputs, advances by dt and returns the outputs (a view into
        the output buffer, overwritten by the next step)."""
        if inputs is not None:
            self._inputs[:] = inputs
            self._check(self._set_name, self._set_inputs())
        if self.fmi_version == 3:
            self._last_successful_time.value = self.time  # in case the FMU leaves it unset
            self._check("fmi3DoStep", self._do_step(self._c, self.time, dt, True, *self._step_outputs))
        else:
            self._check("fmi2DoStep", self._do_step(self._c, ctypes.c_double(self.time), ctypes.c_double(dt), 1))
        self.time += dt
        out = self.read()
        if not np.all(np.isfinite(out)):
            bad = [n for n, v in zip(self.output_names, out) if not math.isfinite(v)]
            raise SimulationError(f"outputs stopped being finite at t = {self.time:.6g} s: {', '.join(bad)}",
                                  "outputs", 0, self.time - dt, self.log)
        return out

    def get(self, names: Sequence[str]) -> np.ndarray:
        """Any Real (FMI 3: Float64 or Float32) variables by name (slow path, for set-up and reports)."""
        refs = []
        for n in names:
            if n not in self.variables:
                raise FMUError(f"{self.path}: no variable named {n!r}")
            refs.append(self.variables[n].value_reference)
        if self.fmi_version == 2:
            return np.array(self._fmu.getReal(refs))
        other = [n for n in names if self.variables[n].type not in FLOAT_TYPES]
        if other:
            raise FMUError(f"{self.path}: {', '.join(other)} not of type Float64 or Float32")
        values = np.empty(len(refs))
        for typ, getter in (("Float64", self._fmu.getFloat64), ("Float32", self._fmu.getFloat32)):
            idx = [i for i, n in enumerate(names) if self.variables[n].type == typ]
            if idx:
                values[idx] = getter([refs[i] for i in idx])
        return values

    def save_state(self):
        """An opaque FMU state (requires canGetAndSetFMUstate / canGetAndSetFMUState)."""
        return self._fmu.getFMUState() if self.fmi_version == 3 else self._fmu.getFMUstate()

    def restore_state(self, state):
        if self.fmi_version == 3:
            self._fmu.setFMUState(state)
        else:
            self._fmu.setFMUstate(state)

    def free_state(self, state):
        if self.fmi_version == 3:
            self._fmu.freeFMUState(state)
        else:
            self._fmu.freeFMUstate(state)

    def close(self):
        """Frees the instance and removes the extracted files."""
        if self._fmu is not None:
            try:
                self._fmu.freeInstance()
            except Exception:  # pragma: no cover - best effort during clean-up
                log.debug("freeInstance failed", exc_info=True)
            self._fmu = None
        shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        if getattr(self, "_fmu", None) is not None or os.path.isdir(getattr(self, "_unzip_dir", "")):
            self.close()
