"""Sweeps: a [sweep] runs contiguous ship blocks, one per value, each the scenario with that value
written in.

Proven here against things the sweep code does not compute itself:
- every ship of a swept run equals, bit for bit, the same ship id of a separate run of its value's
  scenario written out by hand (no [sweep]), for a motion sweep (each block its own shared truth), a
  grade sweep (the blocks run different kernels and draw different sensor terms) and two zipped
  keys; with shards that cross the block boundaries;
- the same bits whatever the shards and time chunks;
- the report's sweep.csv equals statistics computed here from the stored final errors, and each
  value's linear theory equals that of the separate run of the value;
- bad input (unknown key, a value that fails validation, no values, ships that do not split): one
  line naming the key, exit status 2.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from fleetins.engine import load_run
from fleetins.engine.cli import main
from fleetins.engine.physics.channels import GROUP_CHANNELS
from fleetins.engine.runner import run_fleet, scenario_for
from fleetins.engine.scenario import ScenarioError, parse_scenario
from fleetins.reports.generate import generate_report
from fleetins.reports.prediction import build_prediction
from fleetins.reports.stats import fleet_statistics
from fleetins.reports.sweep import group_sample_sigma, sweep_groups
from test_cli import assert_one_error_line

# {speed}, {phase}, {grade}, {roll}, {bias_sigma} are written in by hand for the separate runs
TEMPLATE = """
[run]
duration = "6 s"
dt = "2 ms"
output_interval = "1 s"
[fleet]
ships = {ships}
seed = 77
sway_phase = "{phase}"
[initial]
latitude = "36 deg"
longitude = "120 deg"
course = "90 deg"
speed = "{speed}"
[oscillation]
roll = [ {{ amplitude = "{roll}", period = "9 s" }} ]
pitch = [ {{ amplitude = "0.5 deg", period = "6 s" }} ]
heave = [ {{ amplitude = "0.3 m", period = "7 s" }} ]
[imu]
grade = "{grade}"
[imu.gyro]
bias_sigma = "{bias_sigma}"
[imu.accel]
bias_sigma = "50 ug"
noise = "20 ug/sqrt(Hz)"
"""
DEFAULTS = {
    "speed": "5 m/s",
    "phase": "fixed",
    "grade": "navigation",
    "roll": "2 deg",
    "bias_sigma": "0.01 deg/h",
}
PER_VALUE = 2

# case: (sweep table, the template fields of each value, other template fields)
CASES = {
    "speed": (
        'key = "initial.speed"\nvalues = ["2 m/s", "6 m/s", "10 kn"]',
        [{"speed": v} for v in ("2 m/s", "6 m/s", "10 kn")],
        {},
    ),
    "grade": (
        'key = "imu.grade"\nvalues = ["navigation", "tactical", "strategic"]',
        [{"grade": v} for v in ("navigation", "tactical", "strategic")],
        {"phase": "random"},
    ),
    "zipped": (
        'key = ["oscillation.roll[0].amplitude", "imu.gyro.bias_sigma"]\n'
        'values = [["1 deg", "0.001 deg/h"], ["4 deg", "0.1 deg/h"], ["8 deg", "1 deg/h"]]',
        [
            {"roll": r, "bias_sigma": b}
            for r, b in (("1 deg", "0.001 deg/h"), ("4 deg", "0.1 deg/h"), ("8 deg", "1 deg/h"))
        ],
        {"phase": "random"},
    ),
}


def text(ships: int, **fields) -> str:
    return TEMPLATE.format(ships=ships, **{**DEFAULTS, **fields})


def swept_text(case: str, ships: int = 3 * PER_VALUE) -> str:
    table, _, fields = CASES[case]
    return text(ships, **fields) + "[sweep]\n" + table + "\n"


RECORDED = 3  # a ship of the second value, in the first shard (which holds ships of two values)


def arrays(run_dir, ships=slice(None)) -> dict[str, np.ndarray]:
    run = load_run(run_dir)
    out = {
        f"{g}/{ch}": np.asarray(getattr(run, g)[ch])[ships]
        for g, chans in GROUP_CHANNELS.items()
        for ch in chans
    }
    out.update({f"sensors/{name}": np.asarray(run.sensors[name])[ships] for name in run.sensors})
    for ship in run.recorded_ships:
        for true in (False, True):
            dtheta, dv = run.imu(ship, true=true)
            out[f"imu/{ship}/{true}/dtheta"], out[f"imu/{ship}/{true}/dv"] = dtheta, dv
    return out


@pytest.fixture(scope="module")
def swept_runs(tmp_path_factory):
    """Each case run once as a sweep (shards of 4 ships: the first holds two values' ships)."""
    out = {}
    for case in CASES:
        sc = parse_scenario(swept_text(case), f"{case}.toml")
        out[case] = run_fleet(
            sc,
            tmp_path_factory.mktemp(case) / "run",
            device="cpu",
            shard_ships=4,
            epoch_chunk=4,
            progress=False,
            record_imu=(RECORDED,),
        )
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_each_ship_is_that_ship_of_a_separate_run_of_its_value(case, swept_runs, tmp_path):
    swept = arrays(swept_runs[case])
    _, values, fields = CASES[case]
    not_drawn = set()
    for i, value in enumerate(values):
        a, b = i * PER_VALUE, (i + 1) * PER_VALUE
        alone = parse_scenario(text(b, **{**fields, **value}), f"{case}.toml")  # ship ids 0 .. b-1
        assert alone.sweep is None
        record = (RECORDED,) if a <= RECORDED < b else ()
        ref = arrays(
            run_fleet(
                alone, tmp_path / f"value{i}", device="cpu", progress=False, record_imu=record
            ),
            slice(a, b),
        )
        for name, values_ref in ref.items():
            got = swept[name] if name.startswith("imu/") else swept[name][a:b]
            np.testing.assert_array_equal(got, values_ref, err_msg=f"{case} value {i}: {name}")
        for name in set(swept) - set(ref) - {n for n in swept if n.startswith("imu/")}:
            # a full-model term another value uses: this value's constant is 0
            assert name.startswith("sensors/") and not swept[name][a:b].any(), name
            not_drawn.add(name)
    if (
        case == "grade"
    ):  # the tactical block draws a full-model term (g-sensitivity) the others do not
        assert not_drawn


def test_same_bits_whatever_the_shards_and_time_chunks(swept_runs, tmp_path, device):
    ref = arrays(swept_runs["grade"])
    sc = parse_scenario(swept_text("grade"), "grade.toml")
    for k, (shard, chunk) in enumerate(((1, 1), (3, 7), (6, 2))):
        got = arrays(
            run_fleet(
                sc,
                tmp_path / f"r{k}",
                device=device,
                shard_ships=shard,
                epoch_chunk=chunk,
                progress=False,
                record_imu=(RECORDED,),
            )
        )
        assert set(got) == set(ref)
        for name in ref:
            np.testing.assert_array_equal(
                got[name], ref[name], err_msg=f"shards of {shard}, chunks of {chunk}: {name}"
            )


def test_the_store_records_the_sweep_and_rebuilds_it(swept_runs):
    run = load_run(swept_runs["zipped"])
    sweep = run.meta["sweep"]
    assert sweep["keys"] == ["oscillation.roll[0].amplitude", "imu.gyro.bias_sigma"]
    assert sweep["values"] == [
        ["1 deg", "0.001 deg/h"],
        ["4 deg", "0.1 deg/h"],
        ["8 deg", "1 deg/h"],
    ]
    assert sweep["ranges"] == [[0, 2], [2, 4], [4, 6]] and sweep["ships_per_value"] == PER_VALUE
    assert [s["roll"][0]["amplitude"] for s in sweep["scenarios"]] == pytest.approx(
        np.radians([1, 4, 8])
    )
    assert run.sweep_profile["lat"].shape[0] == 3
    rebuilt = scenario_for(run.meta, run.path)  # what --resume and the Dask workers run
    assert (
        rebuilt.sweep.labels == tuple(sweep["labels"])
        and rebuilt.sweep.ships_per_value == PER_VALUE
    )
    assert json.loads(json.dumps(rebuilt.to_dict())) == run.meta["scenario"]


def test_repair_rewrites_the_values_truth_profiles(swept_runs, tmp_path, capsys):
    import shutil

    from fleetins.engine.store import StoreDamage, check_store

    run_dir = tmp_path / "run"
    shutil.copytree(swept_runs["speed"], run_dir)
    before = arrays(run_dir)
    profile = {name: np.asarray(a) for name, a in load_run(run_dir).sweep_profile.items()}
    (
        run_dir / "data.zarr" / "sweep_profile" / "lat" / "c" / "2" / "0"
    ).unlink()  # the third value's
    with pytest.raises(StoreDamage, match="sweep_profile/lat"):
        load_run(run_dir)
    assert main(["run", "--resume", str(run_dir), "--repair", "--device", "cpu", "--quiet"]) == 0
    assert not check_store(run_dir, full=True)
    repaired = load_run(run_dir)
    for name, values in profile.items():
        np.testing.assert_array_equal(
            np.asarray(repaired.sweep_profile[name]), values, err_msg=name
        )
    after = arrays(run_dir)
    for name in before:
        np.testing.assert_array_equal(after[name], before[name], err_msg=name)


def _final(run_dir):
    run = load_run(run_dir)
    errors = {ch: np.asarray(run.error[ch]) for ch in GROUP_CHANNELS["error"]}
    finite = np.logical_and.reduce([np.isfinite(v).all(axis=1) for v in errors.values()])
    return run, {ch: v[:, -1] for ch, v in errors.items()}, finite


@pytest.mark.parametrize("case", ["speed", "zipped"])
def test_report_groups_by_value_with_each_values_own_theory(case, swept_runs, tmp_path):
    out = generate_report(swept_runs[case], tmp_path / "report", progress=False, log=lambda _: None)
    pages = out["summary"]["page_names"]
    assert (
        "sweep_page" in pages and "budget_page" not in pages
    )  # no fleet-wide theory over mixed models
    assert "theory_page" not in pages
    assert pages[pages.index("sweep_page") + 1 :][:6] == [
        f"sweep_{kind}_page_{i}" for i in range(3) for kind in ("budget", "theory")
    ]
    with open(out["sweep_csv"]) as f:
        rows = list(csv.DictReader(f))
    run, last, finite = _final(swept_runs[case])
    stats = fleet_statistics(run)
    groups = sweep_groups(run, stats)
    assert len(rows) == len(groups) == 3
    _, values, fields = CASES[case]
    for i, row in enumerate(rows):
        a, b = i * PER_VALUE, (i + 1) * PER_VALUE
        keep = finite[a:b]
        radial = np.hypot(last["pos_n"][a:b], last["pos_e"][a:b])[keep]
        velocity = np.hypot(last["vel_n"][a:b], last["vel_e"][a:b])[keep]
        heading = np.abs(last["heading"][a:b])[keep]
        assert (int(row["ship0"]), int(row["ship1"]), int(row["finite_ships"])) == (
            a,
            b,
            int(keep.sum()),
        )
        assert row["label"] == run.meta["sweep"]["labels"][i]
        expected = {
            "cep_m": np.median(radial),
            "r95_m": np.percentile(radial, 95),
            "drms2_m": 2 * np.sqrt(np.mean(radial**2)),
            "vel_p50_m_s": np.median(velocity),
            "vel_p95_m_s": np.percentile(velocity, 95),
            "heading_p50_rad": np.median(heading),
            "heading_p95_rad": np.percentile(heading, 95),
        }
        for column, value in expected.items():
            assert float(row[column]) == pytest.approx(value, rel=1e-14, abs=0), (i, column)
        group = groups[i]  # what the value's theory page draws; read one ship at a time, the same
        one_by_one = group_sample_sigma(run, a, b, keep, budget=8 * run.epochs)
        for ch, sigma in group.sample_sigma.items():
            direct = np.std(np.asarray(run.error[ch])[a:b][keep], axis=0, ddof=1)
            np.testing.assert_allclose(sigma, direct, rtol=1e-12, atol=0, err_msg=ch)
            np.testing.assert_allclose(one_by_one[ch], direct, rtol=1e-12, atol=0, err_msg=ch)
        if (
            case == "speed"
        ):  # one trajectory per value (fixed phases): the value's theory is its separate run's
            alone = parse_scenario(text(PER_VALUE, **{**fields, **values[i]}), f"{case}.toml")
            pred = build_prediction(
                load_run(run_fleet(alone, tmp_path / f"alone{i}", device="cpu", progress=False))
            )
            for ch, sigma in pred.sigma_dict().items():
                np.testing.assert_allclose(
                    group.prediction.sigma(ch), sigma, rtol=1e-12, atol=0, err_msg=ch
                )
            assert float(row["cep_pred_m"]) == pytest.approx(
                float(pred.radial_percentile("pos", 0.5, [-1])[0]), rel=1e-12
            )
            assert float(row["r95_pred_m"]) == pytest.approx(
                float(pred.radial_percentile("pos", 0.95, [-1])[0]), rel=1e-12
            )
            assert float(row["heading_p95_pred_rad"]) == pytest.approx(
                float(pred.abs_percentile("heading", 0.95, [-1])[0]), rel=1e-12
            )
    if (
        case == "zipped"
    ):  # the gyro bias sigma grows 1000-fold over the values: so does the heading theory
        theory = [float(r["heading_p95_pred_rad"]) for r in rows]
        assert theory[0] < theory[1] < theory[2]


def test_a_numeric_sweep_plots_against_its_si_values():
    sc = parse_scenario(swept_text("speed"), "speed.toml")
    assert sc.sweep.dimension == "speed"
    assert sc.sweep.numeric == pytest.approx((2.0, 6.0, 10 * 1852 / 3600))
    assert [b.speed for b in sc.sweep.scenarios] == pytest.approx(sc.sweep.numeric)
    assert parse_scenario(swept_text("grade"), "grade.toml").sweep.numeric is None
    assert (
        parse_scenario(swept_text("zipped"), "zipped.toml").sweep.numeric is None
    )  # two keys: by position


def test_any_value_key_of_the_scenario_can_be_swept():
    """The mechanism is generic over the parser's keys: a key of any table, an integer, a segment's
    value."""
    base = (
        text(4)
        + '[[motion.segment]]\nkind = "accelerate"\nduration = "2 s"\nacceleration = "0.1 m/s^2"\n'
    )
    cases = {
        "fleet.sway_phase": (["fixed", "random"], lambda b: b.sway_phase),
        "motion.segment[0].acceleration": (
            ["0.1 m/s^2", "0.5 m/s^2"],
            lambda b: b.segments[0].acceleration,
        ),
        "run.algorithm": (["two-sample", "high-order"], lambda b: b.algorithm),
        "imu.accel.NoiseDensity": (
            ["20 ug/sqrt(Hz)", "40 ug/sqrt(Hz)"],
            lambda b: b.accel.noise_density[0],
        ),
    }
    for key, (values, read) in cases.items():
        table = f"[sweep]\nkey = {json.dumps(key)}\nvalues = {json.dumps(values)}\n"
        sc = parse_scenario(base + table, "any.toml")
        got = [read(b) for b in sc.sweep.scenarios]
        assert got[0] != got[1], key
        assert sc.sweep.keys == (key,) and sc.sweep.ranges() == [(0, 2), (2, 4)]
    # a whole array of tables: each block flies its own manoeuvre
    table = (
        '[sweep]\nkey = "motion.segment"\nvalues = [ [ { kind = "straight", duration = "6 s" } ], '
        '[ { kind = "turn", duration = "6 s", turn = "30 deg" } ] ]\n'
    )
    sc = parse_scenario(base + table, "any.toml")
    assert [b.segments[0].kind for b in sc.sweep.scenarios] == ["straight", "turn"]
    assert sc.sweep.scenarios[1].segments[0].turn_rate == pytest.approx(np.radians(30) / 6)
    # the spelling the file uses is replaced by the swept one (one spelling per term)
    sc = parse_scenario(
        base
        + '[sweep]\nkey = "imu.accel.NoiseDensity"\nvalues = ["1 ug/sqrt(Hz)"]\nships_per_value '
        "= 4\n",
        "any.toml",
    )
    assert sc.accel.noise_density[0] == pytest.approx(1e-6 * 9.80665)


def _sweep(table: str, ships: int = 6) -> str:
    return text(ships) + "[sweep]\n" + table + "\n"


BAD = {
    "unknown-key": (
        _sweep('key = "imu.gyro.bias_sigmaa"\nvalues = ["1 deg/h", "2 deg/h"]'),
        "sweep.key",
        "unknown key",
    ),
    "unknown-table": (
        _sweep('key = "imu.gyr.bias_sigma"\nvalues = ["1 deg/h", "2 deg/h"]'),
        "sweep.key",
        "unknown key",
    ),
    "not-a-value": (
        _sweep('key = "imu.gyro"\nvalues = ["1 deg/h", "2 deg/h"]'),
        "sweep.key",
        "table",
    ),
    "no-such-term": (
        _sweep('key = "oscillation.roll[3].amplitude"\nvalues = ["1 deg", "2 deg"]'),
        "sweep.key",
        "roll[3]",
    ),
    "shared-key": (
        _sweep('key = "run.dt"\nvalues = ["1 ms", "2 ms"]'),
        "sweep.key",
        "cannot be swept",
    ),
    "bad-value": (
        _sweep('key = "imu.gyro.bias_sigma"\nvalues = ["1 deg/h", "-2 deg/h"]'),
        "sweep.values[1]",
        "imu.gyro.bias_sigma",
    ),
    "bad-unit": (
        _sweep('key = "initial.speed"\nvalues = ["1 m/s", "2 m"]'),
        "sweep.values[1]",
        "initial.speed",
    ),
    "bad-grade": (
        _sweep('key = "imu.grade"\nvalues = ["navigation", "excellent"]'),
        "sweep.values[1]",
        "excellent",
    ),
    "bad-elsewhere": (
        _sweep('key = "oscillation.pitch[0].amplitude"\nvalues = ["1 deg", "90 deg"]'),
        "sweep.values[1]",
        "oscillation.pitch: pitch_mean plus the amplitudes reaches 90 deg",
    ),
    "no-values": (_sweep('key = "initial.speed"\nvalues = []'), "sweep.values", "empty"),
    "no-key": (_sweep('values = ["1 m/s"]'), "sweep.key", "missing"),
    "repeated": (
        _sweep('key = "initial.speed"\nvalues = ["1 m/s", "1 m/s"]'),
        "sweep.values[1]",
        "repeats",
    ),
    "zipped-short": (
        _sweep('key = ["initial.speed", "imu.gyro.noise"]\nvalues = [["1 m/s"], ["2 m/s"]]'),
        "sweep.values[0]",
        "2 value",
    ),
    "not-divisible": (
        _sweep('key = "initial.speed"\nvalues = ["1 m/s", "2 m/s", "3 m/s", "4 m/s"]'),
        "fleet.ships",
        "multiple of 4",
    ),
    "per-value-inconsistent": (
        _sweep('key = "initial.speed"\nvalues = ["1 m/s", "2 m/s"]\nships_per_value = 2'),
        "sweep.ships_per_value",
        "fleet.ships = 6",
    ),
    "per-value-zero": (
        _sweep('key = "initial.speed"\nvalues = ["1 m/s", "2 m/s"]\nships_per_value = 0'),
        "sweep.ships_per_value",
        ">= 1",
    ),
    "unknown-sweep-key": (
        _sweep('key = "initial.speed"\nvalues = ["1 m/s", "2 m/s"]\nships = 2'),
        "sweep.ships",
        "unknown key",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
@pytest.mark.parametrize("command", ["check", "run"])
def test_bad_sweep_is_one_line_naming_the_key(case, command, tmp_path, capsys):
    content, key, word = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(content)
    argv = [command, str(path)] + (
        ["--out", str(tmp_path / "out"), "--device", "cpu", "--quiet"]
        if command == "run"
        else ["--no-estimate"]
    )
    assert main(argv) == 2
    line = assert_one_error_line(capsys, str(path), word=word)
    assert f": {key}: " in line, line
    assert not (tmp_path / "out").exists()


def test_ships_override_must_split_into_the_values(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(_sweep('key = "initial.speed"\nvalues = ["1 m/s", "2 m/s"]'))
    assert main(["run", str(path), "--ships", "5", "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert ": --ships: " in assert_one_error_line(capsys, str(path), word="multiple of 2")
    sc = parse_scenario(path.read_text(), str(path), ships=8)
    assert sc.sweep.ships_per_value == 4 and sc.sweep.ranges() == [(0, 4), (4, 8)]
    assert sc.with_overrides(ships=2).sweep.ranges() == [(0, 1), (1, 2)]
    with pytest.raises(ScenarioError, match="--ships"):
        sc.with_overrides(ships=3)


def test_shipped_sweep_scenario_parses():
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scenarios" / "sweep-gyro-grade.toml"
    sc = parse_scenario(path.read_text(), str(path))
    assert sc.sweep.keys == ("imu.gyro.grade",) and sc.ships == 300
    assert [b.gyro.grade for b in sc.sweep.scenarios] == ["strategic", "navigation", "tactical"]
    assert {b.accel.grade for b in sc.sweep.scenarios} == {"navigation"}


def test_dask_workers_compute_the_same_sweep(swept_runs, tmp_path):
    """The workers rebuild the sweep from run.json (`scenario_for`) and split their shards alike."""
    pytest.importorskip("dask.distributed")
    from fleetins.engine.distributed import complete_run_dask
    from fleetins.engine.runner import RunRequest, create_run

    sc = parse_scenario(swept_text("grade"), "grade.toml")
    writer = create_run(
        sc,
        tmp_path / "dask",
        RunRequest(
            record_imu=(RECORDED,),
            overrides={"ships": sc.ships, "seed": sc.seed, "duration": sc.duration},
        ),
        device="cpu",
        shard_ships=4,
        epoch_chunk=4,
    )
    complete_run_dask(writer.run_dir, workers=2, progress=False)
    ref, got = arrays(swept_runs["grade"]), arrays(tmp_path / "dask")
    assert set(got) == set(ref)
    for name in ref:
        np.testing.assert_array_equal(got[name], ref[name], err_msg=name)
