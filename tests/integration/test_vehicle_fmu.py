"""The catalogue vehicles' FMUs through fmpy: valid FMI 2.0 with a unit on every Real, per-axle
outputs, the same numbers as the time-domain model they ship, and bad input as fmi2Error."""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from halftruck_phys import catalogue
from halftruck_phys.vehicle import variant
from halftruck_phys.vehicle_fmu import VEHICLE_FMUS, axle_slug
from halftruck_phys.vehicle_model import VehicleModel

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("ident", list(VEHICLE_FMUS))
def test_every_vehicle_fmu_is_valid_and_every_real_has_a_unit(component_fmus, ident):
    from fmpy.validation import validate_fmu

    path = component_fmus[ident]
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    assert root.get("modelName") == ident
    reals = [v for v in root.iter("ScalarVariable") if v.find("Real") is not None]
    assert reals and all(v.find("Real").get("unit") for v in reals)
    names = {v.get("name") for v in root.iter("ScalarVariable")}
    for a in catalogue.vehicle(VEHICLE_FMUS[ident]).axles:
        assert {f"P_{axle_slug(a.name)}", f"dlc_{axle_slug(a.name)}"} <= names


@pytest.mark.parametrize("air", [False, True])
def test_the_artic5_fmu_gives_its_models_wheel_loads_on_the_bump(component_fmus, air):
    from fmpy import simulate_fmu

    p = {"road": 2, "V": 50 / 3.6, "bump_start": 2.0, "load": 0.5, "air_variant": air}
    v = variant(catalogue.vehicle("artic5"), "air" if air else "steel")
    names = [f"P_{axle_slug(a.name)}" for a in v.axles] + ["a_w"]
    res = simulate_fmu(str(component_fmus["Artic5"]), start_values=p, stop_time=2.0,
                       output_interval=0.01, output=names + [f"dlc_{axle_slug(a.name)}"
                                                             for a in v.axles])
    model = VehicleModel(v, 0.5, "bump", p)
    run = model.simulate(2.0)
    want = np.array(run.wheel_loads)[9::10]  # at the 10-ms communication points
    got = np.column_stack([res[n] for n in names[:-1]])[1:]
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-9 * np.max(np.abs(want))
    assert np.max(np.abs(want - np.array(run.static_wheel_loads))) > 1e3  # the bump moved it
    for i, a in enumerate(v.axles):
        assert res[f"dlc_{axle_slug(a.name)}"][-1] == pytest.approx(run.indices["dlc"][i],
                                                                    rel=1e-9)


def test_a_vehicle_fmu_refuses_a_sine_road_with_fmi2error(component_fmus, has_shim, capfd):
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    if not has_shim:
        pytest.skip("the status shim turns the slave's failure into fmi2Error")
    with pytest.raises(FMICallException, match="status 3"):
        simulate_fmu(str(component_fmus["Rigid2"]), start_values={"road": 1}, stop_time=0.1)
    assert "road = 1: a vehicle FMU drives 2 (bump) or 4 (ISO 8608)" in capfd.readouterr().err
