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
