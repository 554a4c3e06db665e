"""The studio's service interface matches the service layer: every member of ``StudioServices`` (and of the
resource ports it returns) exists on ``Services`` and accepts the parameters the studio passes."""

from __future__ import annotations

import inspect

import pytest

from server.services import Services
from web import services_port

PORTS = {
    "line_types": services_port.LineTypesPort,
    "models": services_port.ModelsPort,
    "datasets": services_port.DatasetsPort,
    "recordings": services_port.RecordingsPort,
    "runs": services_port.RunsPort,
    "jobs": services_port.JobsPort,
}


def _methods(protocol: type) -> dict[str, inspect.Signature]:
    return {
        name: inspect.signature(member)
        for name, member in vars(protocol).items()
        if inspect.isfunction(member) and not name.startswith("_")
    }


def _assert_accepts(implementation: object, name: str, wanted: inspect.Signature) -> None:
    have = inspect.signature(getattr(implementation, name)).parameters
    for param in list(wanted.parameters.values())[1:]:  # skip self
        assert param.name in have, f"{name}() lacks parameter {param.name!r}"
        assert have[param.name].kind == param.kind, f"{name}({param.name}) is {have[param.name].kind}, not {param.kind}"
        if param.default is not inspect.Parameter.empty:
            assert have[param.name].default is not inspect.Parameter.empty, f"{name}({param.name}) needs a default"


@pytest.mark.parametrize("attribute", sorted(PORTS))
def test_every_resource_port_method_exists_with_the_parameters_the_studio_uses(services, attribute):
    resource = getattr(services, attribute)
    for name, wanted in _methods(PORTS[attribute]).items():
        _assert_accepts(type(resource), name, wanted)


def test_the_facade_has_every_port_and_job_starter(services):
    assert isinstance(services, Services)
    properties = {n for n, m in vars(services_port.StudioServices).items() if isinstance(m, property)}
    assert properties == set(PORTS)
    for name, wanted in _methods(services_port.StudioServices).items():
        _assert_accepts(Services, name, wanted)
