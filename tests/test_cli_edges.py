"""Output targets checked before any work (a file in the way, a directory that cannot be written),
messages shown as written (brackets are not markup), finished results never lost to a failed write."""

from __future__ import annotations

import os
import subprocess

import numpy as np
import pytest

from flexjoint._outputs import OutputError, check_output_dir, check_output_file


@pytest.fixture
def unwritable_dir(tmp_path):
    """A directory this process cannot write into. Not as root by chmod (root ignores the mode
    bits): there ``chattr +i`` (immutable), or the test is skipped with the reason."""
    d = tmp_path / "ro"
    d.mkdir()
    if os.geteuid() != 0:
        d.chmod(0o555)
        yield d
        d.chmod(0o755)
        return
    r = subprocess.run(["chattr", "+i", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"running as root (chmod does not stop root's writes) and chattr +i is refused: {r.stderr.strip()}")
    try:
        try:
            (d / "probe").write_text("x")
            pytest.skip("running as root and the immutable directory still takes writes")
        except OSError:
            pass
        yield d
    finally:
        subprocess.run(["chattr", "-i", str(d)], capture_output=True)


def test_output_checks(tmp_path, unwritable_dir):
    f = tmp_path / "afile"
    f.write_text("x")
    with pytest.raises(OutputError, match=r"--out .*afile: exists and is a file; expected a directory"):
        check_output_dir(f)
    with pytest.raises(OutputError, match=r"afile/runs: .*afile is a file, not a directory"):
        check_output_dir(f / "runs")
    with pytest.raises(OutputError, match=r"cannot write in .*ro \("):
        check_output_dir(unwritable_dir / "new" / "deeper")
    with pytest.raises(OutputError, match=r"is a directory; expected a file name"):
        check_output_file(tmp_path)
    with pytest.raises(OutputError, match=r"needs about 1e\+06 GB of disk, but only"):
        check_output_dir(tmp_path / "x", need_bytes=1e15)
    assert check_output_dir(tmp_path / "new" / "deeper") and not (tmp_path / "new").exists()  # nothing created
    assert check_output_file(tmp_path / "new" / "x.csv")


def _commands(tmp_path, out):
    cfg = tmp_path / "run.toml"
    cfg.write_text('robot = "miro3"\nduration = 0.1\n[controller]\nname = "cascaded"\n[trajectory]\nname = "periodic"\n')
    sweep = tmp_path / "s.toml"
    sweep.write_text("kind = \"grid\"\n")
    return {
        "reproduce": ["reproduce", "--out", out, "--quick", "--only", "fig3", "--no-progress"],
        "simulate": ["simulate", cfg, "--out", out, "--no-progress"],
        "sweep": ["sweep", sweep, "--out", out, "--no-progress"],
        "excite friction": ["excite", "friction", "--out", out],
        "excite rigid": ["excite", "rigid", "--out", out],
        "identify friction": ["identify", "friction", tmp_path / "log.csv", "--out", out],
        "identify rigid": ["identify", "rigid", tmp_path / "log.csv", "--out", out],
    }


@pytest.mark.parametrize("cmd", ["reproduce", "simulate", "sweep", "excite friction", "excite rigid",
                                 "identify friction", "identify rigid"])
def test_out_as_a_file_or_unwritable_is_one_message_before_any_work(tmp_path, cli, cmd, unwritable_dir):
    f = tmp_path / "afile"
    f.write_text("x")
    for out, must in ((f, "exists and is a file"), (f / "sub", "is a file, not a directory"),
                      (unwritable_dir / "out", "cannot write in")):
        code, text = cli(*_commands(tmp_path, out)[cmd])
        assert code == 2, (cmd, out, text)
        assert text.startswith("error: --out ") and must in text and "Traceback" not in text, text
        assert "GB is free" not in text  # not the misleading disk-space message
    assert f.read_text() == "x"


def test_report_and_export_check_their_targets(tmp_path, cli, unwritable_dir):
    from flexjoint.sim import RunResult

    f = tmp_path / "afile"
    f.write_text("x")
    code, text = cli("report", f)
    assert code == 2 and "not a directory" in text and "Traceback" not in text
    t = np.arange(5) * 1e-3
    RunResult(t, {"tau": np.ones((5, 2))}, meta={"run_id": "r"}).save(tmp_path / "runs" / "r")
    code, text = cli("export", tmp_path / "runs" / "r", "--out", tmp_path)
    assert code == 2 and "is a directory; expected a file name" in text
    code, text = cli("export", tmp_path / "runs" / "r", "--out", unwritable_dir / "x.csv")
    assert code == 2 and "cannot write in" in text
    code, text = cli("export", tmp_path / "runs" / "r", "--out", f / "x.csv")
    assert code == 2 and "is a file, not a directory" in text


def test_export_default_is_the_working_directory_and_parquet_carries_the_meta(tmp_path, cli, monkeypatch):
    import json

    import pyarrow.parquet as pq

    from flexjoint.sim import RunResult

    t = np.arange(5) * 1e-3
    RunResult(t, {"tau": np.ones((5, 2))}, meta={"run_id": "r", "robot": "x"}).save(tmp_path / "runs" / "r")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code, text = cli("export", tmp_path / "runs" / "r", "--format", "parquet")
    assert code == 0 and (work / "r.parquet").exists() and not (tmp_path / "runs" / "r" / "r.parquet").exists()
    md = pq.read_schema(work / "r.parquet").metadata
    assert json.loads(md[b"flexjoint_meta"])["robot"] == "x" and b"flexjoint" in md
    assert pq.read_table(work / "r.parquet").column("tau[2]").to_pylist() == [1.0] * 5


def test_messages_show_brackets_as_written(capsys):
    """fail() and warn() print their text verbatim: rich markup would swallow [dask] or [1, 2]."""
    import typer

    from flexjoint.cli.common import fail, warn

    warn("a value [1, 2] and [bold]x[/]")
    with pytest.raises(typer.Exit) as e:
        fail("--scheduler needs Dask: pip install 'flexjoint[dask]'")
    err = " ".join(capsys.readouterr().err.split())
    assert e.value.exit_code == 2
    assert "pip install 'flexjoint[dask]'" in err and "a value [1, 2] and [bold]x[/]" in err


def test_config_value_with_brackets_is_shown(tmp_path, cli):
    cfg = tmp_path / "run.toml"
    cfg.write_text('robot = "miro3"\nduration = "[5]"\n[controller]\nname = "cascaded"\n[trajectory]\nname = "periodic"\n')
    code, text = cli("simulate", cfg, "--out", tmp_path / "o", "--no-progress")
    assert code == 2 and "duration: expected a number, got '[5]'" in text, text


def test_a_finished_identification_is_saved_when_its_directory_fails(tmp_path, capsys):
    """Writing fails after the fit (the directory became read-only): the result goes to a new
    temporary directory, and the one message names both."""
    import errno

    import typer

    from flexjoint.cli.identify import _save

    out = tmp_path / "out"

    def write(dest):
        if dest == out:
            raise OSError(errno.EROFS, "Read-only file system")
        (dest / "identification.json").write_text("{}")

    with pytest.raises(typer.Exit) as e:
        _save(out, write)
    err = " ".join(capsys.readouterr().err.split())
    assert e.value.exit_code == 2 and "cannot write the result (Read-only file system)" in err
    saved = err.split("it is saved in ")[1].split(" instead")[0]
    assert (tmp_path.parent / saved).exists() or os.path.exists(os.path.join(saved, "identification.json"))


def test_sweep_rows_are_saved_when_runs_parquet_cannot_be_written(tmp_path, unwritable_dir):
    import pandas as pd

    from flexjoint.sweep.execute import SweepOutputError, _write

    with pytest.raises(SweepOutputError) as e:
        _write([{"run": 0, "status": "ok"}, {"run": 1, "status": "ok"}], unwritable_dir / "runs.parquet")
    assert "the 2 finished run(s) are saved in" in str(e.value)
    assert len(pd.read_parquet(e.value.saved)) == 2
