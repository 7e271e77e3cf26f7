"""The `fleetins` command line: every bad input is exit status 2 and one `error:` line on stderr
naming the file and the key (never a traceback); a short run of the seed scenario prints the summary
and writes a loadable store."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fleetins.engine import load_run
from fleetins.engine.cli import main
from fleetins.engine.physics.channels import ERROR_CHANNELS, GROUP_CHANNELS

REPO = Path(__file__).resolve().parents[1]
SEED = REPO / "scenarios" / "seed-paper.toml"
SEED_TEXT = SEED.read_text()


def _replace(old: str, new: str):
    def make(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, 1)

    return make


def _write(tmp_path: Path, name: str, content) -> Path:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is None:
        pass  # missing file
    elif content == "<dir>":
        path.mkdir()
    else:
        path.write_text(content)
    return path


# id: (file content: str | bytes | None (missing) | "<dir>" | transform of the seed text, expected
# key or None, a word of the expected message)
FILE_CASES = {
    "missing-file": (None, None, "cannot read"),
    "directory": ("<dir>", None, "cannot read"),
    "not-utf8": (b"\x80\x81\xfe binary \x00", None, "UTF-8"),
    "not-toml": ("this is not = = toml [\n", None, "invalid TOML"),
    "unknown-key": (
        _replace("seed = 20140313", "seed = 20140313\nsheeps = 3"),
        "fleet.sheeps",
        "unknown key",
    ),
    "unknown-key-misspelt": (
        _replace('bias = "0.01 deg/h"', 'biass = "0.01 deg/h"'),
        "imu.gyro.biass",
        "bias",
    ),
    "unknown-table": (_replace("[fleet]", "[flet]"), "flet", "unknown key"),
    "wrong-type-string-for-int": (
        _replace("ships = 1\n", 'ships = "1"\n'),
        "fleet.ships",
        "integer",
    ),
    "wrong-type-bare-number": (_replace('dt = "2 ms"', "dt = 0.002"), "run.dt", "unit"),
    "wrong-type-table": (
        _replace('latitude = "36 deg"', "latitude = { deg = 36 }"),
        "initial.latitude",
        None,
    ),
    "wrong-unit": (_replace('dt = "2 ms"', 'dt = "2 m"'), "run.dt", "unit"),
    "wrong-unit-dimension": (
        _replace('bias = "0.01 deg/h"', 'bias = "0.01 m/s"'),
        "imu.gyro.bias",
        "unit",
    ),
    "latitude-above-90": (
        _replace('latitude = "36 deg"', 'latitude = "91 deg"'),
        "initial.latitude",
        "range",
    ),
    "latitude-below-90": (
        _replace('latitude = "36 deg"', 'latitude = "-90.5 deg"'),
        "initial.latitude",
        "range",
    ),
    "dt-zero": (_replace('dt = "2 ms"', 'dt = "0 ms"'), "run.dt", "> 0"),
    "dt-negative": (_replace('dt = "2 ms"', 'dt = "-2 ms"'), "run.dt", "> 0"),
    "ships-zero-in-file": (_replace("ships = 1\n", "ships = 0\n"), "fleet.ships", "between 1"),
    "ships-negative-in-file": (_replace("ships = 1\n", "ships = -4\n"), "fleet.ships", "between 1"),
    "duration-not-multiple-in-file": (
        _replace('duration = "1450 s"', 'duration = "1.0001 s"'),
        "run.duration",
        "multiple",
    ),
    "missing-required": (_replace('latitude = "36 deg"\n', ""), "initial.latitude", "missing"),
}
# command-line overrides (only `run` takes them): args, key, word
OVERRIDE_CASES = {
    "ships-zero": (["--ships", "0"], "--ships", "between 1"),
    "ships-negative": (["--ships", "-2"], "--ships", "between 1"),
    "duration-not-multiple": (["--duration", "1.0001"], "--duration", "multiple"),
    "duration-zero": (["--duration", "0"], "--duration", "> 0"),
    "duration-nan": (["--duration", "nan"], "--duration", "finite"),
    "duration-unit": (["--duration", "1 parsec"], "--duration", "unknown time unit"),
    "duration-not-a-time": (["--duration", "3 m"], "--duration", None),
    "seed-negative": (["--seed", "-1"], "--seed", None),
}


def assert_one_error_line(capsys_or_pair, *names: str, word: str | None = None) -> str:
    out, err = capsys_or_pair if isinstance(capsys_or_pair, tuple) else capsys_or_pair.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one stderr line, got:\n{err}"
    line = lines[0]
    assert line.startswith("error: "), line
    for name in names:
        assert name in line, f"{name!r} not named in {line!r}"
    if word:
        assert word in line, f"{word!r} not in {line!r}"
    assert "Traceback" not in out + err
    return line


def _bad_file(tmp_path: Path, case: str) -> tuple[Path, str | None, str | None]:
    content, key, word = FILE_CASES[case]
    if callable(content):
        content = content(SEED_TEXT)
    return _write(tmp_path, f"{case}.toml", content), key, word


@pytest.mark.parametrize("case", list(FILE_CASES))
@pytest.mark.parametrize("command", ["check", "run"])
def test_bad_scenario_file(command, case, tmp_path, capsys):
    path, key, word = _bad_file(tmp_path, case)
    out_dir = tmp_path / "out"
    argv = [command, str(path)] + (
        ["--out", str(out_dir), "--device", "cpu", "--quiet"] if command == "run" else []
    )
    assert main(argv) == 2
    line = assert_one_error_line(capsys, str(path), *([key] if key else []), word=word)
    if key:
        assert f": {key}: " in line  # the key as a key, not as a word of the message
    assert not (out_dir / "run.json").exists()


@pytest.mark.parametrize("case", list(OVERRIDE_CASES))
def test_bad_run_override(case, tmp_path, capsys):
    args, key, word = OVERRIDE_CASES[case]
    out_dir = tmp_path / "out"
    assert main(["run", str(SEED), *args, "--out", str(out_dir), "--quiet"]) == 2
    assert_one_error_line(capsys, str(SEED), key, word=word)
    assert not out_dir.exists()


def test_run_duration_with_a_unit_is_the_same_run(tmp_path, capsys):
    """`--duration "2 s"`, as the scenario files write times, runs what `--duration 2` runs."""
    runs = []
    for i, text in enumerate(("2 s", "2", "2000 ms")):
        out = tmp_path / f"r{i}"
        argv = ["run", "moored", "--ships", "1", "--duration", text, "--out", str(out)]
        assert main([*argv, "--device", "cpu", "--quiet"]) == 0, text
        runs.append(load_run(out))
    assert [r.meta["scenario"]["duration"] for r in runs] == [2.0, 2.0, 2.0]
    assert np.array_equal(runs[0].error["pos_n"], runs[1].error["pos_n"])


@pytest.mark.parametrize(
    "cmd, names",
    [
        (["check", "{bad}"], ["{bad}", "imu.gyro.biass"]),
        (["run", "{bad}", "--out", "{tmp}/out"], ["{bad}", "imu.gyro.biass"]),
        (["run", str(SEED), "--ships", "0", "--out", "{tmp}/out"], [str(SEED), "--ships"]),
        (
            ["run", str(SEED), "--duration", "1.0001", "--out", "{tmp}/out"],
            [str(SEED), "--duration"],
        ),
        (["run", "--resume", "{tmp}"], ["{tmp}", "run.json"]),
        (["report", "{tmp}/nothing-here"], ["{tmp}/nothing-here"]),
    ],
    ids=["check", "run", "run-ships", "run-duration", "resume", "report"],
)
def test_errors_through_a_real_process_have_no_traceback(cmd, names, tmp_path):
    bad, _, _ = _bad_file(tmp_path, "unknown-key-misspelt")
    argv = [a.format(bad=bad, tmp=tmp_path) for a in cmd]
    proc = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert_one_error_line(
        (proc.stdout, proc.stderr), *[n.format(bad=bad, tmp=tmp_path) for n in names]
    )
    assert proc.stdout == ""
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args, word",
    [
        (["--record-imu", "3"], "--record-imu"),
        (["--device", "tpu"], "--device"),
        (["--shard-ships", "-1"], "--shard-ships"),
    ],
)
def test_run_option_errors_after_warp_starts_are_one_line(args, word, tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fleetins.engine.cli",
            "run",
            str(SEED),
            "--duration",
            "2",
            "--out",
            str(tmp_path / "out"),
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert_one_error_line((proc.stdout, proc.stderr), word)


def test_run_option_errors_in_process(tmp_path, capsys):
    for args, word in (
        (["--record-imu", "3"], "ship 3"),
        (["--device", "tpu"], "--device"),
        (["--shard-ships", "-1"], "--shard-ships"),
    ):
        assert (
            main(["run", str(SEED), "--duration", "2", "--out", str(tmp_path / "out"), *args]) == 2
        )
        assert_one_error_line(capsys, word)
        assert not (tmp_path / "out" / "run.json").exists()


def test_shard_ships_zero_is_an_error(tmp_path, capsys):
    rc = main(
        [
            "run",
            str(SEED),
            "--duration",
            "1",
            "--shard-ships",
            "0",
            "--device",
            "cpu",
            "--quiet",
            "--out",
            str(tmp_path / "out"),
        ]
    )
    captured = capsys.readouterr()
    assert rc == 2
    assert_one_error_line(("", captured.err), "--shard-ships")


def test_resume_of_a_non_run_directory(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("not a run")
    for d in (empty, tmp_path / "missing"):
        assert main(["run", "--resume", str(d), "--quiet"]) == 2
        assert_one_error_line(capsys, str(d), word="run.json")
    assert not (empty / "shards").exists() and sorted(p.name for p in empty.iterdir()) == [
        "notes.txt"
    ]
    # a foreign run.json
    (empty / "run.json").write_text('{"format": "something-else/9"}')
    assert main(["run", "--resume", str(empty)]) == 2
    assert_one_error_line(capsys, str(empty / "run.json"), word="format")
    (empty / "run.json").write_text("{ torn")
    assert main(["run", "--resume", str(empty)]) == 2
    assert_one_error_line(capsys, str(empty / "run.json"), word="unreadable")
    # --resume with a scenario as well
    assert main(["run", str(SEED), "--resume", str(empty)]) == 2
    assert_one_error_line(capsys, "--resume")


def test_report_on_a_missing_directory(tmp_path, capsys):
    missing = tmp_path / "no-such-run"
    assert main(["report", str(missing)]) == 2
    assert_one_error_line(capsys, str(missing))
    assert not missing.exists()


def test_check_seed_scenario(capsys):
    assert main(["check", str(SEED)]) == 0
    out = capsys.readouterr().out
    assert "ok" in out and "seed-paper" in out and "1 ship," in out and "725000 updates" in out
    assert "store about 2.11 MiB before compression" in out and "run time on this machine" in out
    assert main(["check", "seed-paper"]) == 0  # a shipped scenario by name
    assert "seed-paper" in capsys.readouterr().out


@pytest.fixture(scope="module")
def seed_run(tmp_path_factory):
    """`fleetins run seed-paper --duration 10` (recording ship 0), in-process; returns (run dir, rc,
    stdout)."""
    import contextlib
    import io

    out_dir = tmp_path_factory.mktemp("seed") / "run"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        rc = main(
            [
                "run",
                str(SEED),
                "--duration",
                "10",
                "--device",
                "cpu",
                "--record-imu",
                "0",
                "--out",
                str(out_dir),
            ]
        )
    return out_dir, rc, stdout.getvalue(), stderr.getvalue()


def test_seed_run_prints_the_summary_and_writes_the_store(seed_run):
    out_dir, rc, out, err = seed_run
    assert rc == 0, err
    assert "Traceback" not in out + err
    # summary table: a header with median and p95, one row per error channel and the horizontal
    # error
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if "median" in line)
    assert lines[header].split() == ["channel", "unit", "median", "p95"]
    rows = {line.split()[0]: line.split() for line in lines[header + 1 :] if line.strip()}
    assert list(rows) == [*ERROR_CHANNELS, "horiz"]
    run = load_run(out_dir)
    arcsec = 180 / math.pi * 3600
    for ch, (_, unit, med, p95) in rows.items():
        med, p95 = float(med), float(p95)
        assert math.isfinite(med) and math.isfinite(p95) and p95 >= med >= 0
        if ch == "horiz":
            final = math.hypot(run.error["pos_n"][0, -1], run.error["pos_e"][0, -1])
        else:
            final = abs(run.error[ch][0, -1]) * (arcsec if unit == "arcsec" else 1.0)
        assert med == pytest.approx(final, rel=1e-4, abs=1e-12), (
            ch
        )  # one ship: median = p95 = its value
        assert p95 == pytest.approx(final, rel=1e-4, abs=1e-12), ch
    assert rows["pos_n"][1] == "m" and rows["att_n"][1] == "arcsec" and rows["vel_n"][1] == "m/s"
    assert float(rows["horiz"][2]) > 0  # the seed IMU has a bias: the error has grown

    meta = json.loads((out_dir / "run.json").read_text())
    for key in ("scenario", "seed", "versions", "device", "dt", "epochs"):
        assert key in meta, key
    assert meta["seed"] == 20140313 and meta["dt"] == 0.002 and meta["epochs"] == 11
    assert meta["device"] == "cpu" and meta["complete"] is True
    assert meta["scenario"]["name"] == "seed-paper" and meta["scenario"]["duration"] == 10.0
    assert {"fleetins", "warp", "numpy", "zarr", "python"} <= set(meta["versions"])

    assert run.t[0] == 0.0 and run.t[-1] == 10.0 and len(run.t) == 11
    assert np.array_equal(run.t, np.arange(11.0))
    for group, channels in GROUP_CHANNELS.items():
        for ch in channels:
            a = getattr(run, group)[ch]
            assert a.shape == (1, 11), (group, ch)
            assert np.all(np.isfinite(a)), (group, ch)


def test_export_imu_errors(seed_run, tmp_path, capsys):
    out_dir, rc, _, _ = seed_run
    assert rc == 0
    for ship in (1, 7, -1):
        assert (
            main(
                ["export-imu", str(out_dir), "--ship", str(ship), "--out", str(tmp_path / "f.csv")]
            )
            == 2
        )
        assert_one_error_line(capsys, str(out_dir), f"ship {ship}", word="not recorded")
        assert not (tmp_path / "f.csv").exists()
    assert main(["export-imu", str(out_dir), "--ship", "0", "--out", str(tmp_path / "f.txt")]) == 2
    assert_one_error_line(capsys, "f.txt", word=".csv")
    assert (
        main(
            [
                "export-imu",
                str(tmp_path / "nothing"),
                "--ship",
                "0",
                "--out",
                str(tmp_path / "f.csv"),
            ]
        )
        == 2
    )
    assert_one_error_line(capsys, str(tmp_path / "nothing"))
    # and the recorded ship exports
    assert main(["export-imu", str(out_dir), "--ship", "0", "--out", str(tmp_path / "f.csv")]) == 0
    assert (tmp_path / "f.csv").exists()


def test_run_into_an_existing_run_is_refused(seed_run, capsys):
    out_dir, rc, _, _ = seed_run
    assert rc == 0
    before = (out_dir / "run.json").read_text()
    assert main(["run", str(SEED), "--duration", "10", "--out", str(out_dir)]) == 2
    assert_one_error_line(capsys, str(out_dir), word="--resume")
    assert (out_dir / "run.json").read_text() == before
