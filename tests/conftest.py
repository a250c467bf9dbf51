import pathlib

import pytest

from codesign.fmubuild import build_fmu

REPO = pathlib.Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def bat_fmu():
    """The bundled BAT FMU, built on demand (cached by source hash)."""
    return build_fmu("bat")


@pytest.fixture
def bat_plant(bat_fmu):
    """A factory of BAT plants with chosen inputs and outputs; all are closed at the end."""
    from codesign.plant import FMUPlant

    plants = []

    def make(inputs=(), outputs=(), **kwargs):
        plant = FMUPlant(bat_fmu, inputs, outputs, **kwargs)
        plants.append(plant)
        return plant

    yield make
    for plant in plants:
        plant.close()
