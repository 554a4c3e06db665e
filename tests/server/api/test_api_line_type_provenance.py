"""Line types the cell cannot build are refused at create/change (422 naming the fields), and a line type that
stored recordings or runs use cannot be deleted, changed or re-created with other parameters (409)."""

from __future__ import annotations

from tests.server.api.test_api_line_types import CUSTOM

#: The QA report's minimal unreachable case: built-in A with a soft line on a 400 mm sleeve.
UNREACHABLE = dict(CUSTOM, name="ik_fail", bending_stiffness_Nm2=0.05, sleeve_length_mm=400.0)


def test_an_unbuildable_line_type_is_refused_on_create_and_on_patch(client):
    response = client.post("/api/line-types", json=UNREACHABLE)
    assert response.status_code == 422, response.text
    body = response.json()
    assert body["field"] == "sleeve_length_mm"
    assert "sleeve_length_mm" in body["message"] and "bending_stiffness_Nm2 >=" in body["allowed"]
    assert client.get("/api/line-types/ik_fail").status_code == 404

    assert client.post("/api/line-types", json=CUSTOM).status_code == 201
    patched = client.patch(
        f"/api/line-types/{CUSTOM['name']}", json={"bending_stiffness_Nm2": 0.05, "sleeve_length_mm": 400}
    )
    assert patched.status_code == 422 and patched.json()["field"] == "sleeve_length_mm"
    assert client.get(f"/api/line-types/{CUSTOM['name']}").json()["sleeve_length_mm"] == CUSTOM["sleeve_length_mm"]


def test_an_unbuildable_inline_line_is_refused_when_the_job_is_submitted(client):
    response = client.post("/api/probe-jobs", json={"line": UNREACHABLE, "cases": [1]})
    assert response.status_code == 422, response.text
    assert response.json()["field"] == "line.sleeve_length_mm"


def test_a_line_type_in_use_cannot_be_deleted_changed_or_reused_with_other_parameters(client, services):
    name = CUSTOM["name"]
    assert client.post("/api/line-types", json=CUSTOM).status_code == 201
    take = services.recordings.start(name, 1, operator="scripted")

    deleted = client.delete(f"/api/line-types/{name}")
    assert deleted.status_code == 409 and deleted.json()["field"] == "name" and take.id in deleted.json()["message"]
    changed = client.patch(f"/api/line-types/{name}", json={"bending_stiffness_Nm2": 1.0})
    assert changed.status_code == 409 and take.id in changed.json()["message"]
    renamed = client.patch(f"/api/line-types/{name}", json={"name": "other"})
    assert renamed.status_code == 409
    assert client.patch(f"/api/line-types/{name}", json={"friction": CUSTOM["friction"]}).status_code == 200

    # An inline line type may repeat the stored one, never give its name other parameters.
    same = services.line_types.resolve(dict(CUSTOM))
    assert same.to_dict() == CUSTOM
    other = client.post("/api/probe-jobs", json={"line": dict(CUSTOM, friction=0.9), "cases": [1]})
    assert other.status_code == 409 and other.json()["field"] == "line.name"

    # Once the recording is gone the line type is free again; its name stays bound to what was recorded.
    services.recordings.discard(take.id)
    inline = services.recordings.start(
        dict(UNREACHABLE, name="inline", sleeve_length_mm=100.0, bending_stiffness_Nm2=5.0), 2
    )  # a buildable line (0.3 mm of sag) other than CUSTOM
    recreated = client.post("/api/line-types", json=dict(CUSTOM, name="inline"))
    assert recreated.status_code == 409 and inline.id in recreated.json()["message"]
    assert client.delete(f"/api/line-types/{name}").status_code == 204
