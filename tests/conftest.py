import pathlib

import pytest

from codesign.fmubuild import build_fmu

REPO = pathlib.Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def bat_fmu():
    """The bundled BAT FMU, built on demand (cached by source hash)."""
    return build_fmu("bat")


@pytest.fixture
def plants():
    """A factory of plants over any FMU; all are closed at the end."""
    from codesign.plant import FMUPlant

    made = []

    def make(fmu, inputs=(), outputs=(), **kwargs):
        plant = FMUPlant(fmu, inputs, outputs, **kwargs)
        made.append(plant)
        return plant

    yield make
    for plant in made:
        plant.close()


@pytest.fixture
def bat_plant(bat_fmu, plants):
    """A factory of BAT plants with chosen inputs and outputs."""
    return lambda inputs=(), outputs=(), **kwargs: plants(bat_fmu, inputs, outputs, **kwargs)


def zip_files(path, files):
    """A zip archive at path holding {name: text}: hand-made (broken) FMUs."""
    import zipfile

    with zipfile.ZipFile(path, "w") as zf:
        for name, text in files.items():
            zf.writestr(name, text)
    return path


#: A generic scenario on the FMI 3.0 state-space test FMU (tests/fmus/statespace3) that maps an array
#: element, a whole array and an output typed in mm; format with fmu, head, input_gain, window_start, duration.
ARRAY_SCENARIO = """
{head}
[plant]
fmu = "{fmu}"
interface = "model_exchange"
integrator = "cvode"
[plant.map]
spring = "A[2,1]"          # -k/m of the state-space form
input_gain = "B"
position = {{ fmu = "y", unit = "mm" }}
[plant.parameters]
input_gain = {input_gain}
[control]
dt = 0.05
[[control.loop]]
name = "p"
measure = "position"
actuate = "u"
sp = 100.0                 # mm
kp = 4.0
ki = 2.0
kd = 2.0
[objective]
expression = "integral((position - p_ref)**2)"
sense = "min"
window_start = {window_start}
[episode]
duration = {duration}
[design]
spring = [-8.0, -1.0]
[outer]
strategy = "gp_bo"
batch_size = 2
iterations = 1
"""
