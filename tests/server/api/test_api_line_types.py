"""Line types through the API: built-ins read-only, custom CRUD with LineType's validation."""

from __future__ import annotations

CUSTOM = {
    "name": "C-20",
    "outer_diameter_mm": 20.0,
    "bending_stiffness_Nm2": 15.0,
    "linear_density_kg_m": 0.8,
    "friction": 0.25,
    "clearance_mm": 1.2,
    "sleeve_length_mm": 90.0,
}


def test_builtins_are_listed_and_read_only(client):
    page = client.get("/api/line-types", params={"limit": 500}).json()
    names = [item["name"] for item in page["items"]]
    assert names[:2] == ["A", "B"] and page["total"] == 18 and all(item["builtin"] for item in page["items"])
    assert client.get("/api/line-types/A").json()["outer_diameter_mm"] == 18.0
    assert client.patch("/api/line-types/A", json={"friction": 0.1}).status_code == 409
    assert client.delete("/api/line-types/A").status_code == 409
    clash = client.post("/api/line-types", json=dict(CUSTOM, name="B"))
    assert clash.status_code == 409 and clash.json()["field"] == "name"


def test_custom_crud(client):
    assert client.post("/api/line-types", json=CUSTOM).status_code == 201
    assert client.post("/api/line-types", json=CUSTOM).status_code == 409
    assert client.get("/api/line-types", params={"builtin": False}).json()["total"] == 1
    updated = client.patch("/api/line-types/C-20", json={"friction": 0.5, "name": "C-20b"})
    assert updated.status_code == 200 and updated.json()["friction"] == 0.5
    assert client.get("/api/line-types/C-20").status_code == 404
    assert client.delete("/api/line-types/C-20b").status_code == 204
    assert client.get("/api/line-types", params={"builtin": False}).json()["total"] == 0


def test_cross_field_rules_of_line_type_are_enforced(client):
    """Ranges that depend on other fields come from LineType itself and name the field."""
    short = client.post("/api/line-types", json=dict(CUSTOM, sleeve_length_mm=30.0))
    assert short.status_code == 422
    assert short.json()["field"] == "sleeve_length_mm" and ">= 40" in short.json()["allowed"]
    loose = client.post(
        "/api/line-types", json=dict(CUSTOM, outer_diameter_mm=6.0, clearance_mm=4.0, sleeve_length_mm=40.0)
    )
    assert loose.status_code == 422 and loose.json()["field"] == "clearance_mm"
    bad_patch = client.patch("/api/line-types/nope", json={"friction": 0.1})
    assert bad_patch.status_code == 404
    assert client.get("/api/line-types", params={"builtin": False}).json()["total"] == 0


def test_range_errors_name_field_and_range(client):
    response = client.post("/api/line-types", json=dict(CUSTOM, friction=9.0))
    body = response.json()
    assert response.status_code == 422 and body["field"] == "body.friction" and body["allowed"] == "<= 1.5"
    unknown = client.post("/api/line-types", json=dict(CUSTOM, colour="red"))
    assert unknown.status_code == 422 and unknown.json()["field"] == "body.colour"


def test_names_usable_in_urls_only(client):
    response = client.post("/api/line-types", json=dict(CUSTOM, name="a/b"))
    assert response.status_code == 422 and response.json()["field"] == "body.name"
