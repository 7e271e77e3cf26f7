"""The store trusts nothing it has not verified (issue 25). run.json and every completion marker
carry the SHA-256 of their own content; a description that does not verify is damage named with its
file, for every reader (report, export-imu, load_run, --resume, --repair): exit 2 and one line
naming the file with nothing written, or, for a shard's marker, a repair to the original bytes.
Runs of the release before these checksums are verified by recomputation. And the doors: no write
into a run's own tree, the run directory held as the run started it, Ctrl-C during creation, a
chunk path that became a directory, `--device ""`."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fleetins.engine import load_run
from fleetins.engine.cli import main
from fleetins.engine.physics.channels import GROUP_CHANNELS
from fleetins.engine.store import (
    DIGEST_KEY,
    LOCK_NAME,
    StoreError,
    check_store,
    read_meta,
    signed,
)

REPO = Path(__file__).resolve().parents[1]
CRUISE = REPO / "scenarios" / "cruise-moderate-sea.toml"
SEED = REPO / "scenarios" / "seed-paper.toml"
RUN = ["--device", "cpu", "--quiet"]
RECORDED = 1  # in shard 0


def file_hashes(run_dir: Path) -> dict:
    """sha256 of every chunk file and every marker's chunk list (what a repair must reproduce)."""
    out = {}
    for p in sorted((run_dir / "data.zarr").rglob("*")):
        if p.is_file() and "/c/" in str(p.relative_to(run_dir)) + "/":
            out[str(p.relative_to(run_dir))] = hashlib.sha256(p.read_bytes()).hexdigest()
    for p in sorted((run_dir / "shards").glob("*.done")):
        out[p.name] = json.loads(p.read_text())["chunks"]
    return out


def snapshot(root: Path) -> dict:
    """Every path under root with its content hash; the lock file's content (the pid of the last
    process that took it) is left out: taking the lock to check a run writes nothing of the run."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_dir():
            out[rel] = "dir"
        elif p.name == LOCK_NAME:
            out[rel] = "lock"
        else:
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A 2-shard cruise run (4 ships, 12 s) with ship 1 recorded."""
    out = tmp_path_factory.mktemp("trust") / "run"
    argv = ["run", str(CRUISE), "--ships", "4", "--duration", "12", "--shard-ships", "2"]
    assert main([*argv, "--record-imu", str(RECORDED), "--out", str(out), *RUN]) == 0
    return out, file_hashes(out)


@pytest.fixture
def run_copy(reference, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(reference[0], out)
    return out


def to_legacy(run_dir: Path) -> None:
    """The run as the release before description checksums wrote it: no run_id and no checksum in
    run.json or in the markers (everything else is the same)."""
    for path in [run_dir / "run.json", *(run_dir / "shards").glob("*.done")]:
        info = json.loads(path.read_text())
        for key in (DIGEST_KEY, "run_id"):
            info.pop(key, None)
        path.write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")


def edit_json(path: Path, change, *, sign: bool = False) -> None:
    info = json.loads(path.read_text())
    change(info)
    path.write_text(json.dumps(signed(info) if sign else info, indent=2, sort_keys=True) + "\n")


def marker(run_dir: Path, shard: int) -> Path:
    return run_dir / "shards" / f"{shard:06d}.done"


def flip_byte(path: Path, offset: int = -5) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x40
    path.write_bytes(bytes(data))


# --------------------------------------------------------------------------------------------------
# the damaged-description table: name -> (edit of a run copy, file the line must name, repairable)
def _set(key, value):
    def change(info):
        info[key] = value

    return change


def _drop(*keys):
    def change(info):
        for key in keys:
            info.pop(key, None)

    return change


def _crc_edit(info):
    rows = info["chunks"]["error/pos_n"]
    rows[0][2] ^= 1


DAMAGE = {
    "marker-without-checksums": (
        lambda r: edit_json(marker(r, 1), _drop("chunks", DIGEST_KEY)),
        "shards/000001.done",
        True,
    ),
    "marker-without-checksums-resigned": (  # re-signed: still no chunk list, still damage
        lambda r: edit_json(marker(r, 1), _drop("chunks"), sign=True),
        "shards/000001.done",
        True,
    ),
    "marker-empty-object": (
        lambda r: marker(r, 0).write_text("{}"),
        "shards/000000.done",
        True,
    ),
    "marker-own-checksum-removed": (
        lambda r: edit_json(marker(r, 1), _drop(DIGEST_KEY)),
        "shards/000001.done",
        True,
    ),
    "marker-crc-edited": (
        lambda r: edit_json(marker(r, 0), _crc_edit),
        "shards/000000.done",
        True,
    ),
    "marker-of-another-run": (
        lambda r: edit_json(marker(r, 1), _set("run_id", "0" * 32), sign=True),
        "shards/000001.done",
        True,
    ),
    "marker-of-another-shard": (
        lambda r: shutil.copyfile(marker(r, 0), marker(r, 1)),
        "shards/000001.done",
        True,
    ),
    "run-json-dt": (lambda r: edit_json(r / "run.json", _set("dt", 0.004)), "run.json", False),
    "run-json-ships-and-shards": (
        lambda r: edit_json(r / "run.json", lambda m: m.update(ships=8, shards=4)),
        "run.json",
        False,
    ),
    "run-json-shards": (
        lambda r: edit_json(r / "run.json", lambda m: m.update(shard_ships=1, shards=4)),
        "run.json",
        False,
    ),
    "run-json-seed": (lambda r: edit_json(r / "run.json", _set("seed", 7)), "run.json", False),
    "run-json-checksum-removed": (
        lambda r: edit_json(r / "run.json", _drop(DIGEST_KEY)),
        "run.json",
        False,
    ),
    "run-json-huge-ships": (
        lambda r: edit_json(r / "run.json", _set("ships", 10**30)),
        "run.json",
        False,
    ),
}

READERS = {
    "report": lambda r, tmp: ["report", str(r), "--out", str(tmp / "report"), "--quiet"],
    "export-imu": lambda r, tmp: [
        "export-imu",
        str(r),
        "--ship",
        str(RECORDED),
        "--out",
        str(tmp / "x.csv"),
    ],
    "resume": lambda r, tmp: ["run", "--resume", str(r), *RUN],
}


def one_line(err: str, *names: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("report: ")]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


@pytest.mark.parametrize("legacy", [False, True], ids=["signed", "legacy"])
@pytest.mark.parametrize("case", list(DAMAGE))
def test_damaged_description_every_reader(case, legacy, run_copy, reference, tmp_path, capsys):
    """Each reader on each damaged description: exit 2 and one line naming the file, nothing
    written; `--repair` restores a damaged marker's shard to the original bytes and refuses a
    damaged run.json (it is what every check trusts)."""
    edit, name, repairable = DAMAGE[case]
    if legacy:
        if "removed" in case or "another-run" in case:
            pytest.skip("a legacy run has no checksums to remove or run id to change")
        if case == "marker-crc-edited":
            pytest.skip("in a legacy marker an edited CRC is a chunk that does not match it")
        to_legacy(run_copy)
    edit(run_copy)
    named = str(run_copy / name)
    with pytest.raises(StoreError) as info:
        load_run(run_copy)
    assert named in str(info.value) and "\n" not in str(info.value), str(info.value)
    before = snapshot(tmp_path)
    for reader, argv in READERS.items():
        assert main(argv(run_copy, tmp_path)) == 2, reader
        one_line(capsys.readouterr().err, named)
        assert snapshot(tmp_path) == before, f"{reader} wrote or deleted something"
    rc = main(["run", "--resume", str(run_copy), "--repair", *RUN])
    out, err = capsys.readouterr()
    if not repairable:
        assert rc == 2
        one_line(err, named)
        assert snapshot(tmp_path) == before, "--repair changed a run whose run.json is damaged"
        return
    assert rc == 0, err
    assert "repairing" in out and "to recompute" in out
    assert file_hashes(run_copy) == reference[1]
    assert not check_store(run_copy, full=True)
    meta = read_meta(run_copy)
    assert meta["complete"] is True and DIGEST_KEY in meta  # a legacy run is signed by its repair
    assert meta["ships"] == 4 and meta["shards"] == 2


def test_huge_ships_under_a_memory_cap(run_copy, tmp_path):
    """`"ships": 10**30` in run.json (and in a legacy run.json, which has no checksum to catch it)
    under a 2 GiB address-space cap: every reader ends in one line naming run.json, none runs out
    of memory."""
    for legacy in (False, True):
        if legacy:
            to_legacy(run_copy)
        edit_json(run_copy / "run.json", _set("ships", 10**30))
        for argv in [
            *(f(run_copy, tmp_path) for f in READERS.values()),
            ["run", "--resume", str(run_copy), "--repair", *RUN],
        ]:
            code = (
                "import resource, sys\n"
                "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
                "from fleetins.engine.cli import main\n"
                f"sys.exit(main({argv!r}))\n"
            )
            proc = subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, timeout=300
            )
            assert proc.returncode == 2, (argv, proc.stderr[-2000:])
            line = one_line(proc.stderr, str(run_copy / "run.json"))
            assert "out of memory" not in line


def test_a_legacy_run_reads_and_is_signed_by_resume(run_copy, reference, tmp_path, capsys):
    """A run of the release before checksums: load_run, export-imu and report read it (verified by
    recomputation and its markers' CRC-32); --resume verifies it in full and signs it."""
    to_legacy(run_copy)
    run = load_run(run_copy)
    assert np.array_equal(run.error["pos_n"], load_run(reference[0]).error["pos_n"])
    assert main(["export-imu", str(run_copy), "--ship", "1", "--out", str(tmp_path / "x.csv")]) == 0
    assert main(["run", "--resume", str(run_copy), *RUN]) == 0
    assert "already complete" in capsys.readouterr().out
    meta = read_meta(run_copy)
    assert DIGEST_KEY in meta and "run_id" in meta
    for p in (run_copy / "shards").glob("*.done"):
        info = json.loads(p.read_text())
        assert info["run_id"] == meta["run_id"] and DIGEST_KEY in info
    assert file_hashes(run_copy) == reference[1]
    assert not check_store(run_copy, full=True)


def test_flipped_byte_in_the_recorded_increments_stops_export(run_copy, tmp_path, capsys):
    """export-imu checks the CRC-32 of every chunk it reads: a flipped byte is storage damage of the
    shard, not a CSV (load_run's reads check it too)."""
    flip_byte(run_copy / "data.zarr" / "imu" / "dtheta" / "c" / "0" / "0" / "0")
    before = snapshot(tmp_path)
    assert main(["export-imu", str(run_copy), "--ship", "1", "--out", str(tmp_path / "x.csv")]) == 2
    one_line(capsys.readouterr().err, "shard 0", "imu/dtheta", "--repair")
    assert snapshot(tmp_path) == before
    run = load_run(run_copy)
    with pytest.raises(StoreError, match="shard 0"):
        run.imu(RECORDED)
    with pytest.raises(StoreError, match="shard 0"):  # the root's arrays verify as well
        run.root["imu/dtheta"][0, :10]
    assert np.isfinite(run.root["error/pos_n"][:, 0]).all()  # an intact chunk reads


def test_chunk_path_that_became_a_directory_is_repaired(run_copy, reference, capsys):
    path = run_copy / "data.zarr" / "nav" / "lat" / "c" / "1" / "0"
    path.unlink()
    path.mkdir()
    (path / "junk").write_text("x")
    assert main(["report", str(run_copy), "--quiet"]) == 2
    one_line(capsys.readouterr().err, "shard 1", "not a regular file")
    assert main(["run", "--resume", str(run_copy), "--repair", *RUN]) == 0
    assert "not files removed (data.zarr/nav/lat/c/1/0)" in capsys.readouterr().out
    assert file_hashes(run_copy) == reference[1]


# --------------------------------------------------------------------------------------------------
# the doors
@pytest.mark.parametrize(
    "argv, names",
    [
        (
            ["run", str(SEED), "--duration", "2", "--out", "{run}/data.zarr/sub", *RUN],
            ["inside the run"],
        ),
        (["run", str(SEED), "--duration", "2", "--out", "{run}/sub", *RUN], ["inside the run"]),
        (["report", "{run}", "--out", "{run}/data.zarr/error"], ["data.zarr", "belongs to"]),
        (["report", "{run}", "--out", "{run}/shards"], ["shards", "belongs to"]),
        (["report", "{run}", "--out", "{run}"], ["a run directory"]),
        (
            ["export-imu", "{run}", "--ship", "1", "--out", "{run}/data.zarr/imu/x.csv"],
            ["data.zarr", "belongs to"],
        ),
        (["export-imu", "{run}", "--ship", "1", "--out", "{run}/x.csv"], ["a run directory"]),
        (
            ["run", str(SEED), "--device", "", "--out", "{tmp}/new", "--quiet"],
            ["--device", "empty"],
        ),
        (["run", "--resume", "{run}", "--device", " ", "--quiet"], ["--device", "empty"]),
        (["bench", "--device", ""], ["--device", "empty"]),
    ],
)
def test_doors_are_shut(argv, names, run_copy, tmp_path, capsys):
    before = snapshot(tmp_path)
    rc = main([a.format(run=run_copy, tmp=tmp_path) for a in argv])
    assert rc == 2
    one_line(capsys.readouterr().err, *names)
    assert snapshot(tmp_path) == before


def test_report_through_a_symlink_into_the_store_is_refused(run_copy, tmp_path, capsys):
    (tmp_path / "link").symlink_to(run_copy / "data.zarr" / "error")
    before = snapshot(run_copy)
    assert main(["report", str(run_copy), "--out", str(tmp_path / "link" / "r")]) == 2
    one_line(capsys.readouterr().err, "belongs to")
    assert snapshot(run_copy) == before


def test_creation_below_a_vanished_directory_is_refused(tmp_path):
    from fleetins.engine.runner import RunRequest, create_run
    from fleetins.engine.scenario import load_scenario
    from fleetins.engine.store import creation_base

    (tmp_path / "parent").mkdir()
    base = creation_base(tmp_path / "parent" / "run")
    (tmp_path / "parent").rmdir()
    sc = load_scenario(SEED, duration=2)
    with pytest.raises(StoreError, match="vanished"):
        create_run(sc, tmp_path / "parent" / "run", RunRequest(), device="cpu", base=base)
    assert not (tmp_path / "parent").exists()
    (tmp_path / "parent").mkdir()  # another directory at the same path: still not the one checked
    with pytest.raises(StoreError, match="vanished or been replaced"):
        create_run(sc, tmp_path / "parent" / "run", RunRequest(), device="cpu", base=base)
    assert list((tmp_path / "parent").iterdir()) == []


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "fleetins.engine.cli", *args]


def _wait_for(path: Path, proc, seconds=120) -> None:
    deadline = time.monotonic() + seconds
    while not path.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert path.exists(), proc.communicate()[1][-2000:]


LONG = ["--ships", "8", "--duration", "1200", "--shard-ships", "4"]


def _stores_equal(a: Path, b: Path) -> None:
    ra, rb = load_run(a, verify="full"), load_run(b, verify="full")
    for group, channels in GROUP_CHANNELS.items():
        for ch in channels:
            assert np.array_equal(getattr(ra, group)[ch], getattr(rb, group)[ch]), (group, ch)


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("longref") / "run"
    assert main(["run", str(CRUISE), *LONG, "--out", str(out), *RUN]) == 0
    return out


@pytest.mark.parametrize("how", ["rename", "repoint-symlink"])
def test_run_directory_is_held_when_moved_mid_run(how, tmp_path, long_reference):
    """The run directory renamed (or its --out symlink re-pointed) after the first chunk: the run
    completes in the directory it started in, bit-identically, and nothing appears at the old
    path (or in the link's new target)."""
    start = tmp_path / "a"
    other = tmp_path / "b"
    out = start
    if how == "repoint-symlink":
        start.mkdir()
        other.mkdir()
        out = tmp_path / "link"
        out.symlink_to(start)
    proc = subprocess.Popen(
        _cli("run", str(CRUISE), *LONG, "--out", str(out), *RUN),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for(start / "data.zarr" / "error" / "pos_n" / "c" / "0" / "0", proc)
        if how == "rename":
            start.rename(other)
            held = other
        else:
            out.unlink()
            out.symlink_to(other)
            held = start
        rc = proc.wait(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    _, err = proc.communicate()
    assert rc == 0, err
    assert "Traceback" not in err
    if how == "rename":
        assert not start.exists(), "a fragment was left at the old path"
        assert f"the run is in {held}" in err
    else:
        assert list(other.iterdir()) == [], "writes followed the re-pointed link"
    _stores_equal(held, long_reference)


def test_ctrl_c_during_creation_keeps_nothing(tmp_path, capsys, monkeypatch):
    """SIGINT (twice) while the store is being made: exit 130, nothing left of the run."""
    from fleetins.engine import store

    real = store._create_array
    sent = []

    def create_array(root, spec):
        if len(sent) < 2:  # Ctrl-C, and again a moment later, while the arrays are made
            sent.append(os.kill(os.getpid(), signal.SIGINT))
        return real(root, spec)

    monkeypatch.setattr(store, "_create_array", create_array)
    out = tmp_path / "new" / "run"
    assert main(["run", str(SEED), "--duration", "2", "--out", str(out), *RUN]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and "nothing was kept" in err
    assert not (tmp_path / "new").exists()
    assert len(sent) == 2


def test_second_ctrl_c_also_exits_130(tmp_path):
    """Two SIGINTs a moment apart during a run: exit 130 (not killed by the signal), a resumable
    run that resumes to a verified store."""
    out = tmp_path / "run"
    proc = subprocess.Popen(
        _cli("run", str(CRUISE), *LONG, "--out", str(out), *RUN),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for(out / "data.zarr" / "error" / "pos_n" / "c" / "0" / "0", proc)
        proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    _, err = proc.communicate()
    assert rc == 130, (rc, err[-2000:])
    assert "Traceback" not in err and f"--resume {out}" in err
    assert main(["run", "--resume", str(out), *RUN]) == 0
    assert not check_store(out, full=True)
