"""``liveline serve`` as a real process: upgrades the database, serves the API and the studio on 127.0.0.1,
stops on SIGINT; and the server package never loads the studio."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys

import httpx
import pytest

from server.cli import main
from server.db.migrate import current_revision, head_revision
from server.db.session import Database
from tests.wait import wait_until


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_json(url: str, process: subprocess.Popen, timeout_s: float = 90.0) -> object:
    def answered() -> object:
        assert process.poll() is None, process.stderr.read() if process.stderr else "server exited"
        try:
            return httpx.get(url, timeout=2).json()
        except httpx.HTTPError:
            return None

    return wait_until(answered, timeout_s=timeout_s, interval_s=0.3, what=f"{url} to answer")


def test_serve_upgrades_and_answers_with_the_studio_next_to_the_api(tmp_path):
    port, studio_port = _free_port(), _free_port()
    env = dict(os.environ, LIVELINE_DATA_DIR=str(tmp_path / "data"), LIVELINE_DASK_SCHEDULER="threads")
    env.pop("LIVELINE_API_TOKEN", None)
    env.pop("LIVELINE_DATABASE_URL", None)
    # The ``liveline`` console script's entry point (the composition root of API and studio).
    command = [sys.executable, "-m", "web.cli", "serve", "--port", str(port), "--studio-port", str(studio_port)]
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        health = _wait_for_json(f"http://127.0.0.1:{port}/api/health", process)
        assert (health["status"], health["database"], health["jobs_running"]) == ("ok", "sqlite", 0), health
        assert health["database_writable"] == health["storage_writable"] == "ok", health
        assert httpx.get(f"http://127.0.0.1:{port}/api/line-types").json()["total"] == 18
        landing = httpx.get(f"http://127.0.0.1:{port}/").text
        assert f"href='http://127.0.0.1:{studio_port}/'" in landing
        studio = httpx.get(f"http://127.0.0.1:{studio_port}/", timeout=10)
        assert studio.status_code == 200 and "<html" in studio.text.lower()
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
    db = Database(f"sqlite:///{tmp_path / 'data' / 'liveline.sqlite3'}")
    assert current_revision(db.engine) == head_revision()
    db.dispose()
    # The data folder it created (database, recordings, models) is the operator's alone.
    assert (tmp_path / "data").stat().st_mode & 0o777 == 0o700
    assert (tmp_path / "data" / "artifacts").stat().st_mode & 0o777 == 0o700


def test_the_server_cli_and_api_never_import_the_studio(tmp_path):
    script = (
        "import sys\n"
        "from server.api import create_app\n"
        "from server.cli import build_parser\n"
        "from server.settings import Settings\n"
        "build_parser().parse_args(['serve', '--no-studio'])\n"
        f"create_app(Settings(_env_file=None, data_dir={str(tmp_path)!r}))\n"
        "print(sorted(m for m in sys.modules if m == 'web' or m.startswith('web.') or m == 'viser'))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def _serve_args(tmp_path, monkeypatch):
    """Settings from a scratch directory, so a test never touches a developer's ./data."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("LIVELINE_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.delenv("LIVELINE_DATABASE_URL", raising=False)
    monkeypatch.delenv("LIVELINE_PORT", raising=False)


@pytest.mark.parametrize("port", ["-1", "0", "70000", "x"])
def test_a_port_out_of_range_is_an_argparse_error_naming_the_option(tmp_path, monkeypatch, capsys, port):
    _serve_args(tmp_path, monkeypatch)
    with pytest.raises(SystemExit) as info:
        main(["serve", "--port", port])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "argument --port" in err and "1..65535" in err and "Traceback" not in err


def test_a_bad_port_setting_names_the_variable(tmp_path, monkeypatch, capsys):
    _serve_args(tmp_path, monkeypatch)
    monkeypatch.setenv("LIVELINE_PORT", "-5")
    assert main(["serve"]) == 2
    assert "LIVELINE_PORT" in capsys.readouterr().err


def _no_studio(services, *, host, port):
    raise AssertionError("the studio must not start when the ports clash")


def test_the_same_api_and_studio_port_fails_before_anything_starts(tmp_path, monkeypatch, capsys):
    _serve_args(tmp_path, monkeypatch)
    port = str(_free_port())
    assert main(["serve", "--port", port, "--studio-port", port], start_studio=_no_studio) == 2
    err = capsys.readouterr().err
    assert "--studio-port" in err and "API on" not in err and "studio on" not in err
    assert not (tmp_path / "data").exists()


def test_a_taken_api_port_fails_before_anything_starts(tmp_path, monkeypatch, capsys):
    _serve_args(tmp_path, monkeypatch)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        assert main(["serve", "--port", port, "--studio-port", str(_free_port())], start_studio=_no_studio) == 2
    err = capsys.readouterr().err
    assert "--port" in err and f"127.0.0.1:{port}" in err and "API on" not in err
    assert not (tmp_path / "data").exists()
