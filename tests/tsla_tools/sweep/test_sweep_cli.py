"""``tsla sweep``: the command runs a sweep file and refuses bad input (exit 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tsla_tools.cli.main import main

SPEC = """\
name: cli
mode: grid
parameters:
  model.pole_mass: {scale: [0.5, 1.5], count: 3}
controllers: [lqr, pi]
disturbance:
  impulse: {target: pole, magnitude: 0.3, width: 0.1, time: 0.5}
duration: 1.5
format: csv
"""


def test_sweep_command_writes_table_summary_and_figures(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    assert "3 cases x 2 controllers = 6 runs" in captured.out
    assert "| lqr | 3 |" in captured.out and "sweep cli: 6/6 runs (100%)" in captured.err
    assert (out / "cases.csv").exists() and (out / "summary.json").exists()
    assert (out / "figures" / "region__model.pole_mass.png").exists()
    # a second run into the same directory needs --overwrite or --resume
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["sweep", str(spec), "--out", str(out), "--resume"]) == 0


@pytest.mark.parametrize("text, words", [
    (SPEC.replace("model.pole_mass", "model.pole_mas"),
     "parameters.model.pole_mas: unknown parameter (did you mean 'model.pole_mass'?)"),
    (SPEC.replace("count: 3", "count: -2"), "parameters.model.pole_mass.count: negative count"),
    (SPEC.replace("[0.5, 1.5]", "[.nan, 1.5]"), "parameters.model.pole_mass.scale[0]"),
    (SPEC.replace("[0.5, 1.5]", "[1.5, 0.5]"), "empty range"),
    (SPEC + "confirm_above: 4\n", "exceed confirm_above=4: confirm with --yes"),
])
def test_bad_sweeps_exit_2_with_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        text: str, words: str) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert words in err and "tsla sweep: error:" in err, err
    if "confirm" not in words:
        assert str(spec) in err


def test_yes_runs_a_large_sweep(tmp_path: Path) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC + "confirm_above: 4\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--yes", "--workers", "1",
                 "--no-figures", "--controllers", "lqr"]) == 0


def test_the_installed_command_runs_worker_processes_once(tmp_path: Path) -> None:
    """``.venv/bin/tsla sweep --workers 2``: the workers (forkserver) import the command's
    main module; it must not run the command again in each of them."""
    import subprocess
    import sys

    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC.replace("count: 3", "count: 12") + "chunk_size: 3\n")
    tsla = Path(sys.executable).parent / "tsla"
    out = tmp_path / "out"
    proc = subprocess.run([str(tsla), "sweep", str(spec), "--out", str(out), "--workers", "2"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("12 cases x 2 controllers = 24 runs") == 1, proc.stdout
    assert "error" not in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.yaml"]


@pytest.mark.parametrize("flags", [["--yes"], ["--yes", "--overwrite"]])
def test_a_folder_the_sweep_did_not_write_is_never_written_into(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str]) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.json").write_text('{"the user\'s": "own"}')
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", *flags]) == 2
    err = capsys.readouterr().err
    assert f"{out} exists and was not written by tsla sweep" in err, err
    assert (out / "summary.json").read_text() == '{"the user\'s": "own"}'
    assert [p.name for p in out.iterdir()] == ["summary.json"]
