"""Reliability as a hostile-but-realistic user tries it: every bad input is exit status 2 and one
`error:` line naming the file and key or the path, with nothing written and nothing deleted; two
runs on one directory cannot mix; Ctrl-C stops at the next time chunk; a full disk leaves a
resumable run and no torn file."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fleetins.engine import load_run
from fleetins.engine.cli import main
from fleetins.engine.physics.channels import GROUP_CHANNELS
from fleetins.engine.store import RunLock, RunWriter, StoreError, done_shards, shard_ranges

REPO = Path(__file__).resolve().parents[1]
SEED = REPO / "scenarios" / "seed-paper.toml"
CRUISE = REPO / "scenarios" / "cruise-moderate-sea.toml"
SEED_TEXT, CRUISE_TEXT = SEED.read_text(), CRUISE.read_text()


def snapshot(root: Path) -> dict:
    """Every path under root with its type and content hash (what a refused command must leave as it
    was)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                out[rel] = ("dir",)
            else:
                out[rel] = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
    return out


def one_error_line(err: str, *names: str) -> str:
    """The one error line of stderr (the report's progress lines, `report: <stage>`, aside)."""
    lines = [line for line in err.strip().splitlines() if not line.startswith("report: ")]
    assert len(lines) == 1, f"expected one stderr line, got:\n{err}"
    assert lines[0].startswith("error: "), lines[0]
    assert "Traceback" not in err
    for name in names:
        assert name in lines[0], f"{name!r} not named in {lines[0]!r}"
    return lines[0]


def edited(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ------------------------------------------------------------------------------ the bad-input table
# id: (files to create {name: text}, argv (with {tmp}), names the line must hold, optional
# setup(tmp))
def _seed_with(old, new):
    return {"bad.toml": edited(SEED_TEXT, old, new)}


def _make_foreign_dir(tmp: Path):
    (tmp / "victim" / "data.zarr").mkdir(parents=True)
    (tmp / "victim" / "data.zarr" / "precious.txt").write_text("not the engine's")


def _make_symlink_to_foreign(tmp: Path):
    _make_foreign_dir(tmp)
    (tmp / "link").symlink_to(tmp / "victim")


def _make_file(tmp: Path):
    (tmp / "afile").write_text("a file, not a directory")


def _make_bad_run_json(content: str):
    def setup(tmp: Path):
        (tmp / "run").mkdir()
        (tmp / "run" / "run.json").write_text(content)

    return setup


RUN = ["--device", "cpu", "--quiet"]
BAD = {
    "name-traversal": (
        _seed_with('name = "seed-paper"', 'name = "../../../x"'),
        ["run", "{tmp}/bad.toml", *RUN],
        ["bad.toml", "run.name", "path separator"],
        None,
    ),
    "name-absolute": (
        _seed_with('name = "seed-paper"', 'name = "/tmp/abs"'),
        ["run", "{tmp}/bad.toml", *RUN],
        ["run.name"],
        None,
    ),
    "name-empty": (
        _seed_with('name = "seed-paper"', 'name = ""'),
        ["run", "{tmp}/bad.toml", *RUN],
        ["run.name", "empty"],
        None,
    ),
    "name-5000": (
        _seed_with('name = "seed-paper"', f'name = "{"n" * 5000}"'),
        ["run", "{tmp}/bad.toml", *RUN],
        ["run.name", "longer than"],
        None,
    ),
    "nesting-5000": (
        {"bad.toml": "x = " + "[" * 5000 + "]" * 5000},
        ["check", "{tmp}/bad.toml"],
        ["bad.toml", "nested too deeply"],
        None,
    ),
    "size-dev-zero": ({}, ["check", "/dev/zero"], ["/dev/zero", "MiB"], None),
    "speed-1e300": (
        _seed_with('speed = "10 m/s"', 'speed = "1e300 m/s"'),
        ["run", "{tmp}/bad.toml", *RUN],
        ["initial.speed", "beyond any vessel"],
        None,
    ),
    "acceleration-1e6": (
        _seed_with('acceleration = "1.5 m/s^2"', 'acceleration = "1e6 m/s^2"'),
        ["check", "{tmp}/bad.toml"],
        ["motion.segment[0].acceleration"],
        None,
    ),
    "speed-reached-in-segment": (
        _seed_with('acceleration = "1.5 m/s^2"', 'acceleration = "5 m/s^2"'),
        ["check", "{tmp}/bad.toml"],
        ["motion.segment[0].acceleration", "reach"],
        None,
    ),
    "roll-rate": (
        _seed_with(
            'roll = [ { amplitude = "5 deg", period = "8 s"',
            'roll = [ { amplitude = "80 deg", period = "0.1 s"',
        ),
        ["check", "{tmp}/bad.toml"],
        ["oscillation.roll", "peak angular rate"],
        None,
    ),
    "sway-period-2dt": (
        _seed_with("sway = []", 'sway = [ { amplitude = "0.1 m", period = "4 ms" } ]'),
        ["check", "{tmp}/bad.toml"],
        ["oscillation.sway[0].period", "cannot represent"],
        None,
    ),
    "gyro-bias": (
        _seed_with('bias = "0.01 deg/h"', 'bias = "1e6 deg/s"'),
        ["check", "{tmp}/bad.toml"],
        ["imu.gyro.bias", "beyond any sensor"],
        None,
    ),
    "dispersion-beyond-pole": (
        {
            "bad.toml": edited(
                edited(CRUISE_TEXT, 'latitude = "', 'latitude = "88.9 deg"\n#'),
                "[fleet]",
                '[fleet]\nposition_sigma = "300 km"',
            )
        },
        ["run", "{tmp}/bad.toml", "--out", "{tmp}/out", *RUN],
        ["fleet.position_sigma", "89"],
        None,
    ),
    "out-existing-file": (
        {},
        ["run", str(SEED), "--duration", "2", "--out", "{tmp}/afile", *RUN],
        ["{tmp}/afile", "not a directory"],
        _make_file,
    ),
    "out-foreign-dir": (
        {},
        ["run", str(SEED), "--duration", "2", "--out", "{tmp}/victim", *RUN],
        ["{tmp}/victim", "not empty"],
        _make_foreign_dir,
    ),
    "out-symlink-to-foreign-dir": (
        {},
        ["run", str(SEED), "--duration", "2", "--out", "{tmp}/link", *RUN],
        ["{tmp}/link", "not empty"],
        _make_symlink_to_foreign,
    ),
    "out-empty": (
        {},
        ["run", str(SEED), "--duration", "2", "--out", "", *RUN],
        ["--out", "empty"],
        None,
    ),
    "out-unwritable": (
        {},
        ["run", str(SEED), "--duration", "2", "--out", "/proc/fleetins-test/run", *RUN],
        ["/proc/fleetins-test"],
        None,
    ),
    "workers-0": (
        {},
        ["run", str(SEED), "--duration", "2", "--out", "{tmp}/out", "--workers", "0", *RUN],
        ["--workers 0"],
        None,
    ),
    "workers-negative": (
        {},
        ["run", str(SEED), "--duration", "2", "--out", "{tmp}/out", "--workers", "-2", *RUN],
        ["--workers -2"],
        None,
    ),
    "workers-and-scheduler": (
        {},
        [
            "run",
            str(SEED),
            "--out",
            "{tmp}/out",
            "--workers",
            "2",
            "--scheduler",
            "tcp://127.0.0.1:1",
            *RUN,
        ],
        ["--workers", "--scheduler"],
        None,
    ),
    "tls-without-scheduler": (
        {},
        ["run", str(SEED), "--out", "{tmp}/out", "--tls-cert", "{tmp}/nothing.pem", *RUN],
        ["--tls"],
        None,
    ),
    "resume-with-ships": (
        {},
        ["run", "--resume", "{tmp}/run", "--ships", "3", *RUN],
        ["--resume", "--ships"],
        None,
    ),
    "resume-with-seed": (
        {},
        ["run", "--resume", "{tmp}/run", "--seed", "3", *RUN],
        ["--seed"],
        None,
    ),
    "resume-with-duration": (
        {},
        ["run", "--resume", "{tmp}/run", "--duration", "3", *RUN],
        ["--duration"],
        None,
    ),
    "resume-with-out": (
        {},
        ["run", "--resume", "{tmp}/run", "--out", "{tmp}/x", *RUN],
        ["--out"],
        None,
    ),
    "repair-without-resume": ({}, ["run", str(SEED), "--repair", *RUN], ["--repair"], None),
    "resume-run-json-list": (
        {},
        ["run", "--resume", "{tmp}/run", *RUN],
        ["{tmp}/run/run.json", "JSON object"],
        _make_bad_run_json("[1, 2]"),
    ),
    "resume-run-json-missing-keys": (
        {},
        ["run", "--resume", "{tmp}/run", *RUN],
        ["{tmp}/run/run.json", "missing key"],
        _make_bad_run_json('{"format": "fleetins-run/1"}'),
    ),
    "report-run-json-list": (
        {},
        ["report", "{tmp}/run"],
        ["{tmp}/run/run.json"],
        _make_bad_run_json("[1, 2]"),
    ),
    "export-run-json-missing-keys": (
        {},
        ["export-imu", "{tmp}/run", "--ship", "0", "--out", "{tmp}/f.csv"],
        ["run.json", "missing key"],
        _make_bad_run_json('{"format": "fleetins-run/1"}'),
    ),
    "bench-sizes-abc": ({}, ["bench", "--sizes", "abc"], ["--sizes", "abc"], None),
    "bench-duration-zero": ({}, ["bench", "--duration", "0"], ["--duration"], None),
    "run-ships-abc": ({}, ["run", str(SEED), "--ships", "abc"], ["--ships"], None),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_and_changes_nothing(case, tmp_path, capsys, monkeypatch):
    files, argv, names, setup = BAD[case]
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    if setup:
        setup(tmp_path)
    monkeypatch.chdir(tmp_path)  # a default --out (runs/<name>) would land here
    before = snapshot(tmp_path)
    rc = main([a.format(tmp=tmp_path) for a in argv])
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    one_error_line(err, *[n.format(tmp=tmp_path) for n in names])
    assert snapshot(tmp_path) == before, "a refused command wrote or deleted something"


def test_tls_files_are_checked(tmp_path, capsys):
    assert (
        main(
            [
                "run",
                str(SEED),
                "--scheduler",
                "tls://127.0.0.1:1",
                "--tls-ca-file",
                str(tmp_path / "ca.pem"),
                "--tls-cert",
                str(tmp_path / "c.pem"),
                "--out",
                str(tmp_path / "out"),
                *RUN,
            ]
        )
        == 2
    )
    one_error_line(capsys.readouterr().err, "--tls-ca-file", "no such file")
    assert not (tmp_path / "out").exists()


def test_unreachable_scheduler_is_one_line_after_the_timeout(tmp_path, capsys, monkeypatch):
    from fleetins.engine import distributed

    monkeypatch.setattr(distributed, "SCHEDULER_TIMEOUT", 1.0)
    monkeypatch.setattr(
        distributed.connect,
        "__kwdefaults__",
        {**distributed.connect.__kwdefaults__, "timeout": 1.0},
    )
    started = time.monotonic()
    rc = main(
        [
            "run",
            str(SEED),
            "--duration",
            "2",
            "--scheduler",
            "tcp://127.0.0.1:9",
            "--out",
            str(tmp_path / "out"),
            *RUN,
        ]
    )
    assert rc == 2
    one_error_line(
        capsys.readouterr().err, "--scheduler tcp://127.0.0.1:9", "cannot connect within 1 s"
    )
    assert time.monotonic() - started < 30
    assert not (
        tmp_path / "out"
    ).exists()  # connected (or refused) before the run directory is made


def test_local_cluster_listens_on_loopback_only():
    from fleetins.engine.distributed import connect

    client, cluster = connect(workers=1)
    try:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert all(
            addr.startswith("tcp://127.0.0.1:") for addr in client.scheduler_info()["workers"]
        )
    finally:
        client.close()
        cluster.close()


def test_near_pole_run_is_refused_before_anything_is_written(tmp_path, capsys):
    """A ship steaming over the pole: ship 0's truth profile (the whole run, before any shard)
    leaves +-89 deg."""
    text = edited(
        edited(SEED_TEXT, 'latitude = "36 deg"', 'latitude = "88.95 deg"'),
        'course = "90 deg"',
        'course = "0 deg"',
    )
    path = tmp_path / "pole.toml"
    path.write_text(text)
    assert main(["run", str(path), "--duration", "100", "--out", str(tmp_path / "out"), *RUN]) == 2
    line = one_error_line(capsys.readouterr().err, "ship 0", "t = ", "latitude", "89")
    assert "valid domain" in line
    assert not (tmp_path / "out").exists()


def test_ship_leaving_the_domain_mid_run_stops_the_run(tmp_path, capsys):
    """Per-ship truth: the host checks every chunk's true latitude; the run stops naming the ship
    and the time, and keeps its complete shards."""
    from fleetins.engine.physics.draws import draw_dispersion
    from fleetins.engine.scenario import parse_scenario

    text = edited(
        edited(
            edited(SEED_TEXT, 'latitude = "36 deg"', 'latitude = "88.99 deg"'),
            'course = "90 deg"',
            'course = "180 deg"',
        ),
        "ships = 1",
        'ships = 4\ncourse_sigma = "120 deg"',
    )
    text = edited(text, 'acceleration = "1.5 m/s^2"', 'acceleration = "0 m/s^2"')
    text = edited(text, 'speed = "10 m/s"', 'speed = "30 m/s"')
    for seed in range(
        200
    ):  # a fleet whose ship 0 heads south (profile fine) and another ship north
        sc = parse_scenario(text, "pole.toml", seed=seed, duration=40)
        north = np.cos(draw_dispersion(sc, np.arange(4))["course0"])
        if north[0] < -0.5 and north[1:].max() > 0.9:
            break
    else:
        pytest.fail("no seed with ship 0 heading south and another north")
    path = tmp_path / "pole.toml"
    path.write_text(text)
    out = tmp_path / "out"
    rc = main(
        [
            "run",
            str(path),
            "--seed",
            str(seed),
            "--duration",
            "40",
            "--shard-ships",
            "1",
            "--out",
            str(out),
            *RUN,
        ]
    )
    assert rc == 2
    line = one_error_line(
        capsys.readouterr().err, "leaves the valid domain", "t = ", "latitude", "keeps its"
    )
    ship = int(line.split("ship ", 1)[1].split()[0])
    assert north[ship] > 0.9
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] is False


# -------------------------------------------------------------------------------------- two writers
def test_two_runs_on_one_directory_cannot_mix(tmp_path):
    """Two `fleetins run` started a moment apart on the same --out (seeds 111 and 222): one runs,
    the other is refused with one line; run.json and every stored channel belong to the one that
    ran."""
    out = tmp_path / "shared-out"
    cmd = [
        sys.executable,
        "-m",
        "fleetins.engine.cli",
        "run",
        str(CRUISE),
        "--ships",
        "4",
        "--duration",
        "30",
        "--out",
        str(out),
        *RUN,
    ]
    procs = [
        subprocess.Popen(
            cmd + ["--seed", seed], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for seed in ("111", "222")
    ]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(rc for rc, _, _ in results)
    assert codes == [0, 2], results
    winner = next(i for i, (rc, _, _) in enumerate(results) if rc == 0)
    loser_err = results[1 - winner][2]
    line = one_error_line(loser_err, str(out))
    assert "another fleetins process" in line or "already holds a run" in line
    seed = (111, 222)[winner]
    run = load_run(out)
    assert run.meta["seed"] == seed and run.meta["complete"] is True
    from fleetins.engine.physics.draws import draw_sensors
    from fleetins.engine.scenario import load_scenario

    expected = draw_sensors(load_scenario(CRUISE, ships=4, seed=seed, duration=30), np.arange(4))
    for name, values in expected.items():
        assert np.array_equal(run.sensors[name], values), name


def test_a_held_lock_refuses_resume_and_create(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(SEED), "--duration", "2", "--out", str(out), *RUN]) == 0
    capsys.readouterr()
    with RunLock(out):
        assert main(["run", "--resume", str(out), *RUN]) == 2
        one_error_line(
            capsys.readouterr().err, str(out), "another fleetins process", f"pid {os.getpid()}"
        )
        with pytest.raises(StoreError, match="another fleetins process"):
            RunWriter(out, lock=True)
    assert main(["run", "--resume", str(out), *RUN]) == 0  # released with the holder
    assert "already complete" in capsys.readouterr().out


def test_interrupted_creation_is_taken_over_but_foreign_files_never(tmp_path, capsys):
    """What a killed creation left (its marker says so) is the engine's own and is replaced;
    anything else is not."""
    out = tmp_path / "run"
    (out / "data.zarr").mkdir(parents=True)
    (out / ".fleetins-creating").write_text("{}")
    (out / "data.zarr" / "zarr.json").write_text("{ torn")
    assert main(["run", str(SEED), "--duration", "2", "--out", str(out), *RUN]) == 0
    assert load_run(out).meta["complete"] is True and not (out / ".fleetins-creating").exists()
    other = tmp_path / "other"
    (other / "data.zarr").mkdir(parents=True)
    (other / ".fleetins-creating").write_text("{}")
    (other / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["run", str(SEED), "--duration", "2", "--out", str(other), *RUN]) == 2
    one_error_line(capsys.readouterr().err, str(other), "notes.txt")
    assert (other / "notes.txt").read_text() == "mine"


# -----------------------------------------------------------------------------------------------
# Ctrl-C
def test_stop_ends_a_shard_at_the_next_time_chunk(tmp_path):
    """The stop flag (set by Ctrl-C or a failing shard) is honoured at the next chunk: one chunk
    computed, then the shard ends without a marker; the run resumes to the same bits as an
    uninterrupted one."""
    from fleetins.engine.runner import RunRequest, ShardStopped, create_run, run_fleet, run_shards
    from fleetins.engine.scenario import load_scenario

    sc = load_scenario(CRUISE, ships=2, duration=40)
    writer = create_run(
        sc, tmp_path / "run", RunRequest(), device="cpu", shard_ships=2, epoch_chunk=4
    )
    stop = threading.Event()
    calls = []

    def progress(n):
        calls.append(n)
        stop.set()  # "Ctrl-C" during the first chunk

    with pytest.raises(ShardStopped):
        run_shards(writer, sc, "cpu", progress=progress, stop=stop)
    assert (
        len(calls) == 1 and calls[0] == 2 * 3 * sc.output_every
    )  # epochs 1..3 of the first 4-epoch chunk
    assert writer.done_shards() == set()
    assert main(["run", "--resume", str(tmp_path / "run"), *RUN]) == 0
    ref = run_fleet(
        sc, tmp_path / "ref", device="cpu", shard_ships=2, epoch_chunk=4, progress=False
    )
    a, b = load_run(tmp_path / "run"), load_run(ref)
    for group, channels in GROUP_CHANNELS.items():
        for ch in channels:
            assert np.array_equal(getattr(a, group)[ch], getattr(b, group)[ch]), (group, ch)


def test_ctrl_c_stops_within_a_chunk_and_counts_shards(tmp_path):
    """SIGINT to a real `fleetins run` (one shard of 8 ships over an hour, ~1 s a chunk): it exits
    130 within a chunk or two, not after the whole shard, says "0 of 1 shards", and leaves a
    resumable run."""
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "fleetins.engine.cli",
        "run",
        str(CRUISE),
        "--ships",
        "8",
        "--duration",
        "3600",
        "--shard-ships",
        "8",
        "--out",
        str(out),
        *RUN,
    ]
    cpu = min(os.sched_getaffinity(0))
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: os.sched_setaffinity(0, {cpu}),
    )
    try:
        chunk = out / "data.zarr" / "error" / "pos_n" / "c" / "0" / "0"
        deadline = time.monotonic() + 120
        while not chunk.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert chunk.exists(), proc.communicate()[1][-2000:]
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=60)
        latency = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    _, err = proc.communicate()
    assert rc == 130, err
    assert "Traceback" not in err
    assert "interrupted: 0 of 1 shards are complete" in err and f"--resume {out}" in err
    assert latency < 20, f"took {latency:.1f} s to stop"  # the shard alone is ~30 s of compute
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] is False and done_shards(out, 1) == set()
    assert not list(out.rglob("*.tmp")) and not list(out.rglob("*.partial"))


# ---------------------------------------------------------------------------------------- full disk
def _enospc_on(monkeypatch, match: str):
    """Zarr's local store fails with ENOSPC on chunk keys containing `match` (the disk fills during
    a shard)."""
    import zarr.storage._local as local

    real = local._put

    def put(path, value, exclusive=False):
        if match in str(path):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, value, exclusive)

    monkeypatch.setattr(local, "_put", put)


def test_full_disk_during_a_run_leaves_a_resumable_run(tmp_path, capsys, monkeypatch):
    from fleetins.engine.runner import run_fleet
    from fleetins.engine.scenario import load_scenario

    out = tmp_path / "run"
    _enospc_on(monkeypatch, f"{os.sep}c{os.sep}1{os.sep}")  # every chunk of shard 1
    rc = main(
        [
            "run",
            str(CRUISE),
            "--ships",
            "4",
            "--duration",
            "20",
            "--shard-ships",
            "2",
            "--out",
            str(out),
            *RUN,
        ]
    )
    monkeypatch.undo()
    _, err = capsys.readouterr()
    assert rc == 2
    line = one_error_line(
        err, "No space left on device", f"--resume {out}", "1 of 2 complete shards"
    )
    assert str(out) in line
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] is False and done_shards(out, 2) == {0}
    assert not list(out.rglob("*.tmp")) and not list(out.rglob("*.partial"))
    assert main(["run", "--resume", str(out), *RUN]) == 0
    ref = run_fleet(
        load_scenario(CRUISE, ships=4, duration=20),
        tmp_path / "ref",
        device="cpu",
        shard_ships=2,
        progress=False,
    )
    a, b = load_run(out, verify="full"), load_run(ref)
    for group, channels in GROUP_CHANNELS.items():
        for ch in channels:
            assert np.array_equal(getattr(a, group)[ch], getattr(b, group)[ch]), (group, ch)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("small") / "run"
    assert (
        main(["run", str(SEED), "--duration", "20", "--record-imu", "0", "--out", str(out), *RUN])
        == 0
    )
    return out


def test_full_disk_during_report_leaves_no_torn_file(small_run, tmp_path, capsys, monkeypatch):
    """ENOSPC as the report's epochs.csv is flushed: exit 2 naming the file, no epochs.csv (a
    previous one would be untouched), no temporary left."""
    real = os.fsync

    def fsync(fd):
        if "epochs.csv" in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    report = tmp_path / "report"
    monkeypatch.setattr(os, "fsync", fsync)
    capsys.readouterr()
    rc = main(["report", str(small_run), "--out", str(report)])
    monkeypatch.undo()
    assert rc == 2
    one_error_line(capsys.readouterr().err, "No space left on device", "epochs.csv")
    assert not (report / "epochs.csv").exists() and not list(report.glob(".*"))


def test_full_disk_tmpfs_report_and_export(small_run, tmp_path, capsys):
    """A real full file system (a 64 KiB tmpfs, where mounting is allowed): report and export-imu
    fail with one line and leave no partial file."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True
    ).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        capsys.readouterr()
        assert (
            main(["export-imu", str(small_run), "--ship", "0", "--out", str(mnt / "imu.csv")]) == 2
        )
        one_error_line(capsys.readouterr().err, "No space left on device")
        assert not (mnt / "imu.csv").exists() and not list(mnt.glob(".*"))
        assert main(["report", str(small_run), "--out", str(mnt / "report")]) == 2
        one_error_line(capsys.readouterr().err, "No space left on device")
        for p in (mnt / "report").glob("*"):
            assert not p.name.startswith("."), f"temporary left: {p}"
            assert p.name != "report.pdf" or p.stat().st_size > 0
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


# -------------------------------------------------------------------------------------- fleet scale
def test_shard_bookkeeping_is_linear(tmp_path):
    """done_shards is one directory listing: 20000 markers are counted in well under a second (it
    used to stat every marker once per shard)."""
    shards = tmp_path / "shards"
    shards.mkdir()
    for i in range(0, 20000, 2):
        (shards / f"{i:06d}.done").write_text("{}")
    (shards / ".000001.done.abc.tmp").write_text("")  # a torn temporary is no marker
    started = time.perf_counter()
    done = done_shards(tmp_path, 20000)
    assert time.perf_counter() - started < 1.0
    assert len(done) == 10000 and 1 not in done and 19998 in done


def test_default_shards_keep_every_core_busy(monkeypatch):
    from fleetins.engine import runner

    monkeypatch.setattr(runner, "cpu_threads", lambda: 2)
    plan = lambda ships: shard_ranges(ships, runner.default_shard_ships(ships, ["cpu"]))  # noqa: E731
    assert [b - a for a, b in plan(6000)] == [
        1500
    ] * 4  # two full rounds on two cores, not 2048+2048+1904
    assert [b - a for a, b in plan(6)] == [3, 3]
    assert [b - a for a, b in plan(1)] == [1]
    for ships in (5, 4097, 6001, 10**6):
        sizes = [b - a for a, b in plan(ships)]
        assert len(sizes) % 2 == 0 or len(sizes) < 2, (ships, len(sizes))
        assert max(sizes) <= 2048 and max(sizes) - min(sizes) <= len(sizes), (
            ships,
            sizes[:3],
            sizes[-3:],
        )


def test_absurd_fleet_is_refused_with_an_estimate(tmp_path, capsys):
    assert main(["check", str(SEED)]) == 0
    assert "before compression" in capsys.readouterr().out
    rc = main(["run", str(SEED), "--ships", "2147483647", "--out", str(tmp_path / "out"), *RUN])
    assert rc == 2
    one_error_line(capsys.readouterr().err, "needs about", "TiB", "free")
    assert not (tmp_path / "out").exists()
    rc = main(
        [
            "run",
            str(SEED),
            "--ships",
            "400000",
            "--duration",
            "1",
            "--shard-ships",
            "1",
            "--out",
            str(tmp_path / "out"),
            *RUN,
        ]
    )
    assert rc == 2
    one_error_line(capsys.readouterr().err, "--shard-ships", "too many")


# -----------------------------------------------------------------------------------------------
# summary
def test_summary_survives_a_nan_ship_and_flags_the_vertical(tmp_path):
    from fleetins.engine.runner import final_error_summary
    from fleetins.engine.physics.channels import ERROR_CHANNELS

    t = np.arange(5.0)
    writer = RunWriter.create(
        tmp_path / "run",
        {"ships": 16, "seed": 1, "dt": 0.002, "scenario_text": ""},
        t=t,
        shard_ships=16,
        epoch_chunk=5,
    )
    errors = {ch: np.full((16, 5), 1e-3) for ch in ERROR_CHANNELS}
    errors["pos_n"][3] = np.nan  # one ship of 16 non-finite
    errors["pos_d"][7, -1] = 111e3  # a free vertical channel 111 km off
    writer.write_epochs(0, 0, {"error": errors})
    writer.mark_done(0, {})
    writer.finish()
    summary = final_error_summary(tmp_path / "run")
    assert all(np.isfinite(med) and np.isfinite(p95) for _, _, med, p95 in summary["rows"])
    assert summary["nonfinite"] == [3] and summary["diverged"] == [7]


def test_report_and_export_out_errors_name_the_path(small_run, tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    before = snapshot(tmp_path)
    for argv, names in (
        (
            ["report", str(small_run), "--out", str(tmp_path / "afile")],
            ["afile", "not a directory"],
        ),
        (["report", str(small_run), "--out", ""], ["--out", "empty"]),
        (
            [
                "export-imu",
                str(small_run),
                "--ship",
                "0",
                "--out",
                str(tmp_path / "afile" / "x.csv"),
            ],
            [str(tmp_path / "afile")],
        ),
        (
            ["export-imu", str(small_run), "--ship", "0", "--out", "/proc/fleetins-test/x.csv"],
            ["/proc/fleetins-test"],
        ),
    ):
        assert main(argv) == 2, argv
        one_error_line(capsys.readouterr().err, *names)
    assert snapshot(tmp_path) == before


def test_export_csv_is_streamed_in_blocks(small_run, tmp_path, monkeypatch, capsys):
    """The CSV is written block by block (no read-back of the whole file): any block size gives the
    same bytes."""
    from fleetins.engine import export

    assert (
        main(["export-imu", str(small_run), "--ship", "0", "--out", str(tmp_path / "a.csv")]) == 0
    )
    monkeypatch.setattr(export, "CSV_BLOCK", 777)
    assert (
        main(["export-imu", str(small_run), "--ship", "0", "--out", str(tmp_path / "b.csv")]) == 0
    )
    a, b = (tmp_path / "a.csv").read_bytes(), (tmp_path / "b.csv").read_bytes()
    assert a == b and a.count(b"\n") == 1 + 2 * 10000
    assert (tmp_path / "a.truth.csv").read_bytes() == (tmp_path / "b.truth.csv").read_bytes()
    assert not list(tmp_path.glob(".*"))


def test_out_of_domain_buffer_is_named():
    from fleetins.engine.physics.channels import N_OUTPUT_CHANNELS, row
    from fleetins.engine.runner import DomainError, check_domain, wrap_longitude

    buf = np.zeros((N_OUTPUT_CHANNELS, 4, 3))
    check_domain(buf, 0, 0, 1.0)
    buf[row("truth", "lat"), 2, 1] = np.radians(90.6)
    with pytest.raises(
        DomainError, match=r"ship 11 leaves the valid domain at t = 12 s: its true latitude 90.6"
    ):
        check_domain(buf, 10, 10, 1.0)
    buf[row("truth", "h"), 1, 2] = np.nan
    with pytest.raises(DomainError, match="ship 12 .* t = 11 s: its true state is not finite"):
        check_domain(buf, 10, 10, 1.0)
    lon = np.array([0.1, np.pi, -np.pi, np.pi + 0.25, -np.pi - 0.25, 5 * np.pi])
    inside = lon[:3].copy()
    wrap_longitude(lon)
    assert np.array_equal(lon[:3], inside)  # bit for bit where no wrap is needed
    assert np.allclose(lon[3:], [-np.pi + 0.25, np.pi - 0.25, -np.pi], atol=1e-12)


def test_bounded_launches_are_bit_identical(tmp_path, monkeypatch):
    """On the CPU a store chunk is computed in launches of bounded work (so that a stop waits for
    one launch, not a whole chunk of a 2048-ship shard): splitting a chunk into launches changes no
    bit, recorded increments included."""
    from fleetins.engine import runner
    from fleetins.engine.scenario import load_scenario

    sc = load_scenario(CRUISE, ships=3, duration=20)
    ref = load_run(
        runner.run_fleet(
            sc, tmp_path / "ref", device="cpu", epoch_chunk=7, record_imu=(1,), progress=False
        )
    )
    monkeypatch.setattr(
        runner, "CPU_LAUNCH_SHIP_STEPS", 3 * 3 * sc.output_every
    )  # 3 epochs a launch
    calls = []
    writer = runner.create_run(
        sc,
        tmp_path / "split",
        runner.RunRequest(record_imu=(1,)),
        device="cpu",
        epoch_chunk=7,
        shard_ships=3,
    )
    runner.run_shards(writer, sc, "cpu", progress=calls.append)
    writer.finish()
    assert len(calls) == 8  # epochs 1-6 in launches of 3+3, 7-13 and 14-20 of 3+3+1
    split = load_run(tmp_path / "split")
    for group, channels in GROUP_CHANNELS.items():
        for ch in channels:
            assert np.array_equal(getattr(split, group)[ch], getattr(ref, group)[ch]), (group, ch)
    for true in (False, True):
        for a, b in zip(split.imu(1, true=true), ref.imu(1, true=true)):
            assert np.array_equal(a, b)


def test_full_disk_while_creating_keeps_nothing(tmp_path, capsys, monkeypatch):
    """ENOSPC while the store's metadata is written: one line, and the directory the run was
    creating is gone."""
    _enospc_on(monkeypatch, "zarr.json")
    out = tmp_path / "new" / "run"
    rc = main(["run", str(SEED), "--duration", "2", "--out", str(out), *RUN])
    monkeypatch.undo()
    assert rc == 2
    one_error_line(capsys.readouterr().err, "No space left on device", "nothing was kept")
    assert not (tmp_path / "new").exists()


def test_read_only_location(tmp_path, capsys):
    mnt = tmp_path / "ro"
    mnt.mkdir()
    if subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(mnt)], capture_output=True
    ).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        assert main(["run", str(SEED), "--duration", "2", "--out", str(mnt / "run"), *RUN]) == 2
        one_error_line(capsys.readouterr().err, str(mnt), "not writable")
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)
