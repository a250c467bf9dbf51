"""The BAT FMU as a tool sees it: validation, declared variables, binary,
generated sources, build cache and the build command's error path."""
import os
import pathlib
import shutil
import subprocess
import sys
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from codesign import fmubuild


REPO = pathlib.Path(__file__).resolve().parent.parent


def test_fmpy_validation_accepts_the_fmu(bat_fmu):
    assert validate_fmu(str(bat_fmu)) == []


def test_every_variable_has_unit_and_description_and_parameters_have_ranges(bat_fmu):
    md = read_model_description(str(bat_fmu))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        assert v.unit in units, v.name
        if v.causality == "parameter":
            assert v.min is not None and v.max is not None, v.name
            assert float(v.min) <= float(v.start) <= float(v.max), v.name


def test_contract_variable_names_exist(bat_fmu):
    names = {v.name: v.causality for v in read_model_description(str(bat_fmu)).modelVariables}
    inputs = "u_center u_stbd u_port rudder v_wind_x v_wind_y v_wind_z".split()
    params = "K_A K_A_H K_A_V x_cm net_buoyancy L_t0 theta_p0 phi_p0 Theta0 Phi0 Psi0 rtol atol max_steps".split()
    outputs = ("x y z u v w phi theta psi p q r Theta Phi Psi L_t theta_p phi_p l1 l2 l3 alpha beta v_app "
               "power_factor tension").split()
    assert all(names[n] == "input" for n in inputs)
    assert all(names[n] == "parameter" for n in params)
    assert all(names[n] == "output" for n in outputs)


def test_shared_library_has_no_dynamic_sundials_dependency(bat_fmu, tmp_path):
    with zipfile.ZipFile(bat_fmu) as z:
        z.extractall(tmp_path)
        assert "documentation/licenses/SUNDIALS-LICENSE.txt" in z.namelist()
    so = tmp_path / "binaries" / "linux64" / "BAT.so"
    dynamic = subprocess.run(["readelf", "--dynamic", "--wide", str(so)], capture_output=True, text=True, check=True).stdout
    needed = [line for line in dynamic.splitlines() if "(NEEDED)" in line]
    assert needed, "readelf found no NEEDED entries at all"
    assert not [line for line in needed if "sundials" in line.lower()]
    symbols = subprocess.run(["readelf", "--dyn-syms", "--wide", str(so)], capture_output=True, text=True, check=True).stdout
    cvode_symbols = [line for line in symbols.splitlines() if " CVode" in line]
    assert not cvode_symbols, "SUNDIALS symbols must be linked in and hidden"
    assert " fmi2DoStep" in symbols


# derive_bat.py --check derives the model with sympy again (seconds of one core since issue 16)
@pytest.mark.parametrize("script", ["variables.py", pytest.param("derive_bat.py", marks=pytest.mark.slow)])
def test_generated_sources_are_up_to_date(script):
    done = subprocess.run([sys.executable, str(REPO / "fmus" / "bat" / script), "--check"], capture_output=True,
                          text=True, timeout=1800, cwd=REPO)
    assert done.returncode == 0, done.stdout + done.stderr


def test_build_is_cached_by_source_hash(bat_fmu, tmp_path):
    assert fmubuild.build_fmu("bat") == bat_fmu
    assert bat_fmu.stat().st_mtime == fmubuild.build_fmu("bat").stat().st_mtime
    copy = tmp_path / "bat"
    shutil.copytree(fmubuild.bundled_fmu_dir("bat"), copy)
    before = fmubuild.source_hash(copy)
    (copy / "src" / "bat_model.c").write_text((copy / "src" / "bat_model.c").read_text() + "\n/* edit */\n")
    assert fmubuild.source_hash(copy) != before


def test_build_fmu_copies_to_out(tmp_path):
    out = fmubuild.build_fmu("bat", out=tmp_path)
    assert out == (tmp_path / "BAT.fmu").resolve() and zipfile.is_zipfile(out)


def test_build_fmu_without_toolchain_says_what_to_install(tmp_path):
    env = dict(os.environ, PATH=str(tmp_path), CODESIGN_CACHE=str(tmp_path / "cache"), CC="")
    proc = subprocess.run([sys.executable, "-m", "codesign.cli", "build-fmu"], capture_output=True, text=True,
                          env=env, cwd=tmp_path)
    assert proc.returncode == 2
    assert "CMake" in proc.stderr and "apt-get install" in proc.stderr
    assert "C compiler" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_build_fmu_cli_prints_the_path_last(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "codesign.cli", "build-fmu", "--out", str(tmp_path / "x.fmu")],
                          capture_output=True, text=True, check=True)
    last = proc.stdout.strip().splitlines()[-1]
    assert pathlib.Path(last) == (tmp_path / "x.fmu").resolve() and zipfile.is_zipfile(last)
