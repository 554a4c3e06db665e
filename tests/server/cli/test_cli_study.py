"""``liveline study``: its options fail at once with one line naming the option (no study runs here)."""

from __future__ import annotations

import socket
import time

import pytest

from server.cli import main
from server.cli.study import scheduler_address
from server.errors import Invalid


def _study(tmp_path, scheduler: str) -> list[str]:
    out = str(tmp_path / "study-out")
    return ["study", "--scheduler", scheduler, "--target", "B", "--seeds", "1", "--condition", "1", "--out", out]


@pytest.mark.parametrize("text", ["bogus", "127.0.0.1:8786", "http://h:1", "tcp://h", "tcp://h:0", "tcp://h:99999"])
def test_a_malformed_scheduler_fails_at_once_naming_the_option_and_the_form(tmp_path, capsys, text):
    started = time.perf_counter()
    assert main(_study(tmp_path, text)) == 2
    err = capsys.readouterr().err
    assert err.startswith("liveline study: error: --scheduler:") and "tcp://host:port" in err
    assert len(err.strip().splitlines()) == 1 and time.perf_counter() - started < 10


def test_a_refused_scheduler_is_one_error_line(tmp_path, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again when the block ends: nothing listens there
    started = time.perf_counter()
    assert main(_study(tmp_path, f"tcp://127.0.0.1:{port}")) == 2
    err = capsys.readouterr().err
    assert "--scheduler" in err and "cannot reach" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and time.perf_counter() - started < 20
    assert not (tmp_path / "study-out").exists()


def test_scheduler_address_forms():
    assert scheduler_address("") is None and scheduler_address("threads") is None
    assert scheduler_address("tcp://10.0.0.2:8786") == ("10.0.0.2", 8786)
    assert scheduler_address("tls://[::1]:8786") == ("::1", 8786)
    with pytest.raises(Invalid):
        scheduler_address("tcp://h:8786/path")


def test_out_that_is_a_file_is_refused_before_any_work(tmp_path, capsys):
    (tmp_path / "afile").write_text("keep")
    args = _study(tmp_path, "threads")
    args[args.index("--out") + 1] = str(tmp_path / "afile")
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "not a directory" in err and (tmp_path / "afile").read_text() == "keep"
