import pytest

from workcell import build_station, load_scenario


@pytest.fixture(scope="session")
def default_scenario():
    return load_scenario()


@pytest.fixture(scope="session")
def default_station(default_scenario):
    return build_station(default_scenario)
