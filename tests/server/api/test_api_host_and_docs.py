"""``server.api.security``: the Host allowlist, /docs from local assets, the landing page's studio link."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api import create_app
from server.api.security import allowed_host_names, studio_link
from server.db.migrate import upgrade
from server.services import Services
from tests.server.api_support import make_settings

TOKEN = "landing-token"


@pytest.fixture
def make_client(tmp_path):
    opened: list[Services] = []

    def build(base_url: str = "http://127.0.0.1:8000", **overrides) -> TestClient:
        services = Services(make_settings(tmp_path / f"s{len(opened)}", **overrides))
        upgrade(services.db.engine)
        opened.append(services)
        return TestClient(create_app(services=services), base_url=base_url)

    yield build
    for services in opened:
        services.close()


@pytest.mark.parametrize("host", ["127.0.0.1:8000", "localhost", "[::1]:8000", "testserver", "studio.lan:8000"])
def test_configured_hosts_are_served(make_client, host):
    client = make_client(allowed_hosts=["testserver", "studio.lan"])
    assert client.get("/api/health", headers={"Host": host}).status_code == 200


@pytest.mark.parametrize("host", ["rebind.evil.example", "rebind.evil.example:8000", "127.0.0.1.evil.example"])
def test_other_hosts_are_refused_before_any_route(make_client, host):
    client = make_client()
    response = client.get("/api/line-types", headers={"Host": host})
    assert response.status_code == 400 and "host" in response.text.lower()
    assert client.post("/api/line-types", json={}, headers={"Host": host}).status_code == 400


def test_host_names_come_from_one_list():
    settings = make_settings(Path("/nonexistent"), host="10.1.2.3", allowed_hosts=["A.lan "])
    names = allowed_host_names(settings)
    assert names[:3] == ["127.0.0.1", "localhost", "::1"] and "10.1.2.3" in names and "a.lan" in names


def test_docs_use_local_assets_only(make_client):
    client = make_client()
    page = client.get("/docs").text
    assert "/docs-assets/swagger-ui-bundle.js" in page and "/docs-assets/swagger-ui.css" in page
    assert "cdn" not in page.lower() and "https://" not in page.split("<body>")[1].split("</body>")[0]
    bundle = client.get("/docs-assets/swagger-ui-bundle.js")
    assert bundle.status_code == 200 and len(bundle.content) > 100_000
    assert client.get("/redoc").status_code == 404


def test_landing_links_the_studio_with_its_token_only_for_a_visitor_who_showed_it(make_client):
    client = make_client(api_token=TOKEN, studio_port=8123)
    anonymous = client.get("/").text
    assert "http://127.0.0.1:8123/" in anonymous and TOKEN not in anonymous
    shown = client.get("/", params={"token": TOKEN}).text
    assert f"http://127.0.0.1:8123/?token={TOKEN}" in shown
    assert TOKEN not in client.get("/", params={"token": "wrong"}).text
    assert f"?token={TOKEN}" in client.get("/", headers={"Authorization": f"Bearer {TOKEN}"}).text


def test_the_studio_link_stays_on_loopback_when_the_api_is_exposed():
    settings = make_settings(Path("/nonexistent"), host="0.0.0.0", studio_port=8080)
    assert studio_link(settings, with_token=False) == "http://127.0.0.1:8080/"
    assert studio_link(make_settings(settings.data_dir, host="::1"), with_token=True) == "http://[::1]:8080/"
