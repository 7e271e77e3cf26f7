"""The store proves its integrity: every completed shard's marker holds the size and CRC-32 of the
chunks it wrote; a missing, truncated or damaged chunk, a damaged marker or deleted array metadata
is named as storage damage of its shard (never reported as physics) by `load_run`, `report` and
`--resume`, and `--resume --repair` recomputes just those shards, bit-identically. The store reads
with xarray (named dimensions, units, consolidated metadata)."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from fleetins.engine import load_run
from fleetins.engine.cli import main
from fleetins.engine.physics.channels import OUTPUT_CHANNELS
from fleetins.engine.store import StoreDamage, check_store, layout, read_meta, write_meta

REPO = Path(__file__).resolve().parents[1]
CRUISE = REPO / "scenarios" / "cruise-moderate-sea.toml"
RUN = ["--device", "cpu", "--quiet"]


def file_hashes(run_dir: Path) -> dict:
    """sha256 of every chunk file and of every marker's checksum list (what a repair must
    reproduce)."""
    out = {}
    for p in sorted((run_dir / "data.zarr").rglob("*")):
        if p.is_file() and "/c/" in str(p.relative_to(run_dir)).replace("\\", "/") + "/":
            out[str(p.relative_to(run_dir))] = hashlib.sha256(p.read_bytes()).hexdigest()
    for p in sorted((run_dir / "shards").glob("*.done")):
        out[p.name] = json.loads(p.read_text())["chunks"]
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A 3-shard cruise run with a recorded ship in shard 1."""
    out = tmp_path_factory.mktemp("integrity") / "run"
    assert (
        main(
            [
                "run",
                str(CRUISE),
                "--ships",
                "5",
                "--duration",
                "12",
                "--shard-ships",
                "2",
                "--record-imu",
                "3",
                "--out",
                str(out),
                *RUN,
            ]
        )
        == 0
    )
    return out, file_hashes(out)


@pytest.fixture
def run_copy(reference, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(reference[0], out)
    return out


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def chunk(run_dir: Path, array: str, *coords) -> Path:
    return run_dir / "data.zarr" / array / "c" / Path(*map(str, coords))


def flip_byte(path: Path, offset: int = -5) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x40
    path.write_bytes(bytes(data))


def assert_repaired(run_dir: Path, reference, capsys, shard_word: str) -> None:
    """Damage named by load_run, report and --resume; --repair recomputes it to the original
    bytes."""
    with pytest.raises(StoreDamage) as info:
        load_run(run_dir, verify="full")
    assert (
        shard_word in str(info.value)
        and "--repair" in str(info.value)
        and "not physics" in str(info.value)
    )
    for argv in (["report", str(run_dir)], ["run", "--resume", str(run_dir), *RUN]):
        assert main(argv) == 2
        line = one_line(capsys)
        assert shard_word in line and f"--resume {run_dir} --repair" in line, line
    assert main(["run", "--resume", str(run_dir), "--repair", *RUN]) == 0
    out = capsys.readouterr().out
    assert "repairing" in out
    assert file_hashes(run_dir) == reference[1]
    assert not check_store(run_dir, full=True)
    assert read_meta(run_dir)["complete"] is True
    assert main(["run", "--resume", str(run_dir), *RUN]) == 0
    assert "already complete" in capsys.readouterr().out


def test_markers_hold_checksums_of_every_chunk(reference):
    run_dir, hashes = reference
    meta = read_meta(run_dir)
    for shard in range(3):
        info = json.loads((run_dir / "shards" / f"{shard:06d}.done").read_text())
        arrays = info["chunks"]
        assert len([a for a in arrays if a.split("/")[0] in ("error", "truth", "nav")]) == len(
            OUTPUT_CHANNELS
        )
        assert ("imu/dtheta" in arrays) == (shard == 1)  # ship 3 is recorded, in shard 1
        for rows in arrays.values():
            for key, size, crc in rows:
                assert key.startswith("c/") and size > 0 and 0 <= crc < 2**32
    assert "t" in meta["integrity"]["created"]


def test_deleted_chunk_is_storage_damage_not_physics(run_copy, reference, capsys):
    chunk(run_copy, "error/pos_n", 1, 0).unlink()
    with pytest.raises(StoreDamage, match="shard 1 damaged"):
        load_run(run_copy)  # the quick check (sizes) already sees it
    assert_repaired(run_copy, reference, capsys, "shard 1")


def test_damaged_chunk_is_found_by_its_checksum(run_copy, reference, capsys):
    flip_byte(chunk(run_copy, "truth/lat", 2, 0))
    load_run(run_copy)  # the same size: only the CRC tells
    assert_repaired(run_copy, reference, capsys, "shard 2")


def test_truncated_recorded_increments(run_copy, reference, capsys):
    path = chunk(run_copy, "imu/dv", 0, 0, 0)
    path.write_bytes(path.read_bytes()[:-100])
    assert_repaired(run_copy, reference, capsys, "shard 1")


def test_damaged_marker(run_copy, reference, capsys):
    (run_copy / "shards" / "000000.done").write_text("{ torn")
    assert_repaired(run_copy, reference, capsys, "shard 0")


def test_deleted_array_and_damaged_t(run_copy, reference, capsys):
    shutil.rmtree(run_copy / "data.zarr" / "nav" / "heading")
    flip_byte(chunk(run_copy, "t", 0))
    assert main(["run", "--resume", str(run_copy), *RUN]) == 2
    line = one_line(capsys)
    assert "data.zarr/nav/heading missing" in line and "--repair" in line
    assert main(["report", str(run_copy)]) == 2
    assert "nav/heading" in one_line(capsys)
    assert main(["run", "--resume", str(run_copy), "--repair", *RUN]) == 0
    assert "array metadata restored (nav/heading)" in capsys.readouterr().out
    assert file_hashes(run_copy) == reference[1]
    assert np.array_equal(load_run(run_copy, verify="full").t, np.arange(13.0))


def test_undecodable_chunk_read_names_the_shard(run_copy):
    path = chunk(run_copy, "error/att_d", 1, 0)
    path.write_bytes(b"\0" * path.stat().st_size)  # same size, not zstd any more
    run = load_run(run_copy)
    with pytest.raises(StoreDamage, match="shard 1"):
        run.error["att_d"]


def test_resume_of_an_incomplete_run_verifies_the_done_shards(run_copy, capsys):
    meta = read_meta(run_copy)
    meta["complete"] = False
    write_meta(run_copy, meta)  # an interrupted run (signed as the engine writes it)
    (run_copy / "shards" / "000002.done").unlink()
    flip_byte(chunk(run_copy, "error/vel_n", 0, 0))
    assert main(["run", "--resume", str(run_copy), *RUN]) == 2
    assert "shard 0" in one_line(capsys)
    assert not (run_copy / "shards" / "000002.done").exists()  # nothing computed on a damaged store


# ------------------------------------------------------------------------------------------------
# xarray
def test_xarray_round_trip(reference):
    xr = pytest.importorskip("xarray")
    run_dir = reference[0]
    run = load_run(run_dir)
    root = json.loads((run_dir / "data.zarr" / "zarr.json").read_text())
    assert "consolidated_metadata" in root
    ds = xr.open_zarr(run_dir / "data.zarr")
    assert ds["t"].dims == ("epoch",) and "t" in ds.coords and np.array_equal(ds["t"].values, run.t)
    tree = xr.open_datatree(run_dir / "data.zarr", engine="zarr")
    for c in OUTPUT_CHANNELS:
        da = tree[f"{c.group}/{c.name}"]
        assert da.dims == ("ship", "epoch"), c
        assert da.attrs["units"] == c.units and da.attrs["long_name"] == c.long_name
        assert np.array_equal(da.values, getattr(run, c.group)[c.name]), c
    for name in run.sensors:
        da = tree[f"sensors/{name}"]
        assert da.dims == ("ship", "axis") and da.attrs["units"] and da.attrs["long_name"]
        assert np.array_equal(da.values, run.sensors[name])
    imu = tree["imu/dtheta"]
    assert imu.dims == ("recorded_ship", "sample", "axis") and imu.attrs["ships"] == [3]
    assert np.array_equal(imu.values[0], run.imu(3)[0])
    for name in run.profile:
        da = tree[f"profile/{name}"]
        assert da.dims[0] == "profile_sample" and da.attrs["units"] and da.attrs["long_name"]
        assert np.array_equal(da.values, run.profile[name])
    for spec in layout(run.meta):  # every array: named dimensions, units and a long name
        da = tree[spec.path]
        assert da.dims == spec.dims and da.attrs["units"] and da.attrs["long_name"], spec.path


def test_xarray_reads_a_repaired_run(run_copy, reference, capsys):
    xr = pytest.importorskip("xarray")
    shutil.rmtree(run_copy / "data.zarr" / "error" / "pos_e")
    assert main(["run", "--resume", str(run_copy), "--repair", *RUN]) == 0
    capsys.readouterr()
    tree = xr.open_datatree(run_copy / "data.zarr", engine="zarr", consolidated=True)
    assert tree["error/pos_e"].dims == ("ship", "epoch")
    assert np.array_equal(tree["error/pos_e"].values, load_run(reference[0]).error["pos_e"])


def test_deleted_store_and_markers_are_repaired(run_copy, reference, capsys):
    """A complete run without its markers is damaged (not complete); one without data.zarr is
    rebuilt whole."""
    for p in (run_copy / "shards").glob("*.done"):
        p.unlink()
    assert main(["run", "--resume", str(run_copy), *RUN]) == 2
    assert "completion marker missing" in one_line(capsys)
    shutil.rmtree(run_copy / "data.zarr")
    assert main(["run", "--resume", str(run_copy), *RUN]) == 2
    assert "cannot open data.zarr" in one_line(capsys)
    assert main(["run", "--resume", str(run_copy), "--repair", *RUN]) == 0
    capsys.readouterr()
    assert file_hashes(run_copy) == reference[1]


def test_direct_chunk_writes_equal_zarr_writes(reference, tmp_path):
    """The shards write whole chunks themselves (RunWriter.write_chunk); each file must be byte for
    byte what Zarr writes for the same values with the array's codecs, full and edge chunks alike,
    and read back through Zarr."""
    import zarr

    from fleetins.engine.store import STORE_CODEC, RunWriter

    rng = np.random.default_rng(3)
    values = rng.standard_normal((7, 5))
    values[1, 2] = np.nan
    root = zarr.open_group(tmp_path / "z", mode="w")
    arr = root.create_array(
        "x", shape=(7, 5), chunks=(4, 3), dtype="f8", fill_value=np.nan, compressors=[STORE_CODEC]
    )
    arr[:] = values
    writer = RunWriter(reference[0])
    try:
        for i, j in ((0, 0), (1, 1), (1, 0), (0, 1)):
            block = values[4 * i : 4 * i + 4, 3 * j : 3 * j + 3]
            target = tmp_path / "run"
            writer.io_dir = target  # write into a scratch tree laid out like data.zarr
            (target / "data.zarr" / "x").mkdir(parents=True, exist_ok=True)
            writer.write_chunk("x", (i, j), block, (4, 3))
            ours = (target / "data.zarr" / "x" / "c" / str(i) / str(j)).read_bytes()
            assert ours == (tmp_path / "z" / "x" / "c" / str(i) / str(j)).read_bytes(), (i, j)
    finally:
        writer.close()
    shutil.copytree(
        tmp_path / "run" / "data.zarr" / "x" / "c", tmp_path / "z" / "x" / "c", dirs_exist_ok=True
    )
    np.testing.assert_array_equal(zarr.open_array(tmp_path / "z" / "x", mode="r")[:], values)
