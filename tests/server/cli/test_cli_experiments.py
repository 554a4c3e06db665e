"""``liveline probe | generate | train | insert | paper | sweep``: options and output paths are checked before
any work, errors name the option the user typed, and outputs never overwrite inputs."""

from __future__ import annotations

import io
import json
import subprocess
import sys

import pytest

from learning.dataset import MAX_SAMPLES, Dataset
from learning.model_file import MAX_PROTOTYPES
from server.cli import checks, main
from tests.server.api_support import synthetic_dataset

COMMANDS = {
    "probe": ["probe", "--line", "A", "--out", "o"],
    "generate": ["generate", "--source", "s", "--target", "B", "--out", "o"],
    "train": ["train", "--data", "d", "--out", "o"],
    "insert": ["insert", "--model", "m", "--line", "B", "--condition", "1"],
    "paper": ["paper"],
    "sweep": ["sweep", "--model", "m", "--line", "B"],
}


@pytest.fixture(autouse=True)
def in_a_scratch_folder(tmp_path, monkeypatch):
    """Commands here run with default output paths (``sweep-out``, ``paper-out``): never in the checkout."""
    monkeypatch.chdir(tmp_path)


class WorkStarted(BaseException):
    """Not an Exception: ``main`` turns those into exit code 70, and this must reach the test."""


@pytest.fixture
def no_work(monkeypatch):
    """Any simulation, generation or training fails the test: the error must come first."""

    def forbidden(*args, **kwargs):
        raise WorkStarted("work started before the options were checked")

    from server.workflows import condition_sweep, generation, paper, probe, training

    monkeypatch.setattr(probe, "record_probe", forbidden)
    monkeypatch.setattr(paper, "record_probes", forbidden)
    monkeypatch.setattr(generation, "generate_for_line", forbidden)
    monkeypatch.setattr(training, "train_model", forbidden)
    monkeypatch.setattr(condition_sweep, "run_condition_sweep", forbidden)


@pytest.fixture
def data(tmp_path):
    return synthetic_dataset(per_class=3).save(tmp_path / "data")


def one_error_line(capsys, *words: str) -> str:
    """The one error line on stderr; a progress bar may have been drawn and cleared (``\\r``) before it."""
    err = capsys.readouterr().err
    assert err.endswith("\n") and "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines and lines[-1].startswith("liveline "), err
    assert all("error" not in line for line in lines[:-1]), err
    lines = lines[-1:]
    assert "Traceback" not in err
    for word in words:
        assert word in lines[0], err
    return lines[0]


@pytest.mark.parametrize("command", sorted(set(COMMANDS) - {"sweep"}))  # sweep seeds by index (--seeds)
def test_a_negative_seed_is_an_argparse_error_naming_the_option_and_range(command, no_work, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*COMMANDS[command], "--seed", "-1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --seed: -1 is out of range (allowed: integer 0..{checks.MAX_SEED})" in err


def test_type_names_are_readable(no_work, capsys):
    with pytest.raises(SystemExit):
        main([*COMMANDS["generate"], "--n", "1e3"])
    err = capsys.readouterr().err
    assert "invalid positive integer value: '1e3'" in err and "_positive_int" not in err


@pytest.mark.parametrize("value", ["-5", "6", "nan", "inf"])
def test_a_step_outside_0_to_5_is_refused_naming_the_option(value, no_work, capsys):
    # A negative step would silently turn the restoring correction around (sim.correction_table).
    with pytest.raises(SystemExit) as exc:
        main([*COMMANDS["paper"], "--step-x-mm", value])
    assert exc.value.code == 2
    assert "argument --step-x-mm:" in capsys.readouterr().err


@pytest.mark.parametrize("out", ["data", "data.npz", "data.json"])
def test_generate_refuses_to_overwrite_its_source(out, data, tmp_path, no_work, capsys):
    before = data.read_bytes()
    code = main(["generate", "--source", str(data), "--target", "B", "--out", str(tmp_path / out)])
    assert code == 2
    one_error_line(capsys, "liveline generate: error: --out:", "same file as --source")
    assert data.read_bytes() == before


def test_train_refuses_to_overwrite_a_dataset_it_reads(data, tmp_path, no_work, capsys):
    other = synthetic_dataset(per_class=3, seed=1).save(tmp_path / "other")
    assert main(["train", "--data", str(other), "--data", str(data), "--out", str(data), "--epochs", "1"]) == 2
    one_error_line(capsys, "--out:", "same file as --data")
    Dataset.load(data)  # still a dataset


@pytest.mark.parametrize("command", ["generate", "train"])
@pytest.mark.parametrize("kind", ["under_a_file", "a_directory", "a_fifo"])
def test_bad_output_paths_are_one_error_line(command, kind, data, tmp_path, no_work, capsys):
    if kind == "under_a_file":
        (tmp_path / "afile").write_text("")
        out = tmp_path / "afile" / "x.npz"
    elif kind == "a_directory":
        out = tmp_path / "dir.npz"
        out.mkdir()
    else:
        import os

        os.mkfifo(tmp_path / "fifo.json")
        out = tmp_path / "fifo"
    argv = (
        ["generate", "--source", str(data), "--target", "B", "--out", str(out)]
        if command == "generate"
        else ["train", "--data", str(data), "--out", str(out)]
    )
    assert main(argv) == 2
    one_error_line(capsys, f"liveline {command}: error: --out:")


def test_generate_n_is_checked_against_the_dataset_row_limit_first(data, tmp_path, no_work, capsys):
    argv = ["generate", "--source", str(data), "--target", "B", "--out", str(tmp_path / "v")]
    assert main([*argv, "--n", str(MAX_SAMPLES + 1)]) == 2
    one_error_line(capsys, "--n:", f"1..{MAX_SAMPLES}")
    assert main([*argv, "--n", "1099511627776"]) == 2
    one_error_line(capsys, "--n:")


def test_probe_checks_out_and_plot_before_probing(tmp_path, no_work, capsys):
    out = tmp_path / "a"
    assert main(["probe", "--line", "A", "--out", str(out), "--plot", str(tmp_path / "a.pdf")]) == 2
    one_error_line(capsys, "--plot:", ".png")
    assert main(["probe", "--line", "A", "--out", str(out), "--plot", str(tmp_path / "a.json")]) == 2
    one_error_line(capsys, "--plot:")
    (tmp_path / "afile").write_text("")
    assert main(["probe", "--line", "A", "--out", str(out), "--plot", str(tmp_path / "afile" / "a.png")]) == 2
    one_error_line(capsys, "--plot:")
    # A plot under a directory that does not exist yet is fine: it is created.
    with pytest.raises(WorkStarted):
        main(["probe", "--line", "A", "--out", str(out), "--plot", str(tmp_path / "new" / "a.png")])
    assert (tmp_path / "new").is_dir()


@pytest.mark.parametrize("command", ["sweep", "paper"])
def test_sweep_and_paper_refuse_a_file_as_output_directory_first(command, tmp_path, no_work, capsys):
    afile = tmp_path / "afile"
    afile.write_text("")
    assert main([*COMMANDS[command], "--out", str(afile)]) == 2
    one_error_line(capsys, f"liveline {command}: error: --out:", "not a directory")


def test_train_prototypes_are_capped_by_the_model_loader_and_the_samples(data, tmp_path, capsys):
    out = str(tmp_path / "m")
    assert main(["train", "--data", str(data), "--out", out, "--prototypes", str(MAX_PROTOTYPES + 1)]) == 2
    one_error_line(capsys, "--prototypes:", str(MAX_PROTOTYPES))
    assert main(["train", "--data", str(data), "--out", out, "--prototypes", "55", "--epochs", "1"]) == 2
    one_error_line(capsys, "--prototypes:", "54 unflagged samples")


def test_train_errors_name_the_option_and_no_validation_split_is_said(data, tmp_path, capsys):
    out = tmp_path / "m"
    for option, value in (("--lr", "0"), ("--lr", "nan"), ("--algorithm", "x"), ("--lr-schedule", "x")):
        assert main(["train", "--data", str(data), "--out", str(out), option, value, "--epochs", "1"]) == 2
        assert capsys.readouterr().err.startswith(f"liveline train: error: {option}:")  # before any bar
    argv = ["train", "--data", str(data), "--out", str(out), "--epochs", "1", "--prototypes", "18"]
    assert main(argv) == 0
    assert "validation accuracy" in capsys.readouterr().out
    # One sample per class (QA's `generate --n 18`): nothing can be held out, so ``accuracy`` is training accuracy.
    tiny = synthetic_dataset(per_class=1).save(tmp_path / "tiny")
    argv = ["train", "--data", str(tiny), "--out", str(out), "--epochs", "1", "--prototypes", "18"]
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_validation"] == 0
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "no validation split" in printed and "validation accuracy" not in printed


def test_insert_controller_errors_name_the_option(data, tmp_path, capsys):
    model = tmp_path / "m"
    assert main(["train", "--data", str(data), "--out", str(model), "--epochs", "1", "--prototypes", "18"]) == 0
    capsys.readouterr()
    argv = ["insert", "--model", str(model), "--line", "B", "--condition", "1"]
    assert main([*argv, "--deadband-N", "-1"]) == 2
    line = one_error_line(capsys, "liveline insert: error: --deadband-N:")
    assert line.startswith("liveline insert")  # no progress bar glued in front
    assert main([*argv, "--condition", "9"]) == 2
    one_error_line(capsys, "--condition:")


def test_error_text_maps_fields_to_options():
    from learning.errors import InvalidInputError
    from server.cli import error_text
    from sim.errors import InvalidParameterError

    assert error_text("train", InvalidInputError("n_prototypes", "17 neurons")) == "--prototypes: 17 neurons"
    assert error_text("generate", InvalidInputError("n_samples", "x")) == "--n: x"
    assert error_text("generate", InvalidParameterError("line", "nope")) == "--target: nope"
    assert error_text("insert", InvalidParameterError("line", "nope")) == "--line: nope"
    assert error_text("insert", InvalidParameterError("rows", "5")).startswith("--step-x-mm / --step-z-mm")
    assert error_text("insert", InvalidParameterError("unmapped", "y")) == "unmapped: y"


class _ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


def test_a_closed_stdout_exits_quietly(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["lines", "list"]) == 141
    assert "Traceback" not in capsys.readouterr().err


def test_help_does_not_import_the_studio():
    code = "import sys, web.cli; print(sorted(m for m in ('viser', 'web.studio', 'fastapi', 'sklearn') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_cli_constants_match_the_cores():
    from server.workflows.seeds import MAX_SEED
    from sim.correction_table import CorrectionTable
    from sim.errors import InvalidParameterError

    assert checks.MAX_SEED == MAX_SEED
    CorrectionTable.restoring(step_x_mm=checks.MAX_STEP)
    with pytest.raises(InvalidParameterError):
        CorrectionTable.restoring(step_x_mm=checks.MAX_STEP * 1.001)


def test_version_prints_the_installed_distribution_version(capsys):
    from importlib.metadata import version

    from server.cli import main

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"liveline {version('liveline-studio')}"


def test_a_bug_is_exit_code_70_with_its_traceback_and_a_disk_problem_is_74(monkeypatch, data, tmp_path, capsys):
    from server.workflows import generation

    def crash(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(generation, "generate_for_line", crash)
    argv = ["generate", "--source", str(data), "--target", "B", "--out", str(tmp_path / "v")]
    assert main(argv) == 70
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError: a bug" in err and "internal error" in err

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(generation, "generate_for_line", disk_full)
    assert main(argv) == 74
    one_error_line(capsys, "liveline generate: error:", "No space left on device")
