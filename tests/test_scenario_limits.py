"""Scenario input beyond physical limits or not a file at all (issue 25): each refused with one
line naming the file and the key that set it (exit 2 from the CLI, ScenarioError from the API),
never accepted, never a hang."""

import os
import signal
from pathlib import Path

import pytest

from fleetins.engine.cli import main
from fleetins.engine.scenario import (
    MAX_DRAWN_OUTAGES,
    MAX_LEVER_ARM,
    MAX_RESOLUTION,
    MIN_UPDATES_PER_PERIOD,
    ScenarioError,
    load_scenario,
)

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
GNSS_OUTAGE = 'outage = [ { start = "2400 s", duration = "300 s" } ]'


def _drawn_outages(count: int) -> str:
    window = '{ start_within = ["100 s", "200 s"], duration = "10 s" }'
    return "outage = [ " + ", ".join([window] * count) + " ]"


# name: (shipped scenario, [(text, replacement)], key, words of the message)
CASES = {
    "gnss antenna lever arm of 1e9 m": (
        "cruise-gnss-aided",
        [(GNSS_OUTAGE, GNSS_OUTAGE + '\nlever_arm = ["1e9 m", "0 m", "0 m"]')],
        "aiding[0].lever_arm",
        [f"{MAX_LEVER_ARM:g} m", "beyond any hull"],
    ),
    "log lever arm of 8 km": (
        "cruise-log-damped",
        [('lever_arm = ["8 m", "0 m", "4 m"]', 'lever_arm = ["8 km", "0 m", "4 m"]')],
        "aiding[0].lever_arm",
        ["beyond any hull"],
    ),
    "filter's assumed antenna lever arm of 1 km": (
        "cruise-gnss-aided",
        [("[filter]", '[filter]\ngnss_lever_arm = "1 km"')],
        "filter.gnss_lever_arm",
        ["beyond any hull"],
    ),
    "gyro resolution of 1 rad": (
        "cruise-tactical-mems",
        [('resolution = "0.1 urad"', 'resolution = "1 rad"')],
        "imu.gyro.resolution",
        [f"<= {MAX_RESOLUTION['gyro']:g} rad"],
    ),
    "gyro rate LSB (MATLAB Resolution) of 1000 rad/s": (
        "cruise-tactical-mems",
        [('resolution = "0.1 urad"', 'Resolution = "1000 rad/s"')],
        "imu.gyro.Resolution",
        ["beyond any sensor"],
    ),
    "accelerometer resolution of 1 m/s": (
        "cruise-tactical-mems",
        [('resolution = "0.01 mm/s"', 'resolution = "1 m/s"')],
        "imu.accel.resolution",
        [f"<= {MAX_RESOLUTION['accel']:g} m/s"],
    ),
    "roll period of 1 ms": (
        "seed-paper",
        [('period = "8 s"', 'period = "1 ms"')],
        "oscillation.roll[0].period",
        [f"{MIN_UPDATES_PER_PERIOD} updates"],
    ),
    "roll frequency of 1 kHz": (
        "seed-paper",
        [('period = "8 s"', 'frequency = "1000 Hz"')],
        "oscillation.roll[0].frequency",
        [f"{MIN_UPDATES_PER_PERIOD} updates"],
    ),
    "natural roll period of the hull of 1 ms": (
        "cruise-sea-state-5",
        [('ship = "frigate"', 'ship = "frigate"\nroll_period = "1 ms"')],
        "sea.roll_period",
        [f"{MIN_UPDATES_PER_PERIOD} updates", "roll"],
    ),
    f"{MAX_DRAWN_OUTAGES + 1} drawn outages": (
        "cruise-gnss-aided",
        [(GNSS_OUTAGE, _drawn_outages(MAX_DRAWN_OUTAGES + 1))],
        f"aiding[0].outage[{MAX_DRAWN_OUTAGES}]",
        [f"first {MAX_DRAWN_OUTAGES} windows"],
    ),
    "damping frequency ratio too high for the log rate": (
        "cruise-log-damped",
        [("frequency_ratio = 1.0", "frequency_ratio = 200.0")],
        "damping.frequency_ratio",
        ["k_v T", "aiding[0].rate"],
    ),
    "damping ratio too high for the log rate": (
        "cruise-log-damped",
        [("damping_ratio = 0.5", "damping_ratio = 100.0")],
        "damping.damping_ratio",
        ["k_v T"],
    ),
    "log too slow for the default gains": (
        "cruise-log-damped",
        [('kind = "log"\nrate = "1 Hz"', 'kind = "log"\nrate = "0.01 Hz"')],
        "aiding[0].rate",
        ["too slow"],
    ),
}


def _write(tmp_path: Path, base: str, edits) -> Path:
    text = (SCENARIOS / f"{base}.toml").read_text()
    for old, new in edits:
        assert old in text, (base, old)
        text = text.replace(old, new, 1)
    path = tmp_path / f"{base}-edited.toml"
    path.write_text(text)
    for csv in SCENARIOS.glob("*.csv"):  # a track file beside the scenario, where it names one
        (tmp_path / csv.name).write_bytes(csv.read_bytes())
    return path


def _one_line_error(argv, capsys) -> str:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, (code, out, err)
    return err.strip()


@pytest.mark.parametrize("case", list(CASES))
def test_physical_limit_is_refused_naming_the_key(case, tmp_path, capsys):
    base, edits, key, words = CASES[case]
    path = _write(tmp_path, base, edits)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert (err.value.path, err.value.key) == (str(path), key), str(err.value)
    assert all(w in err.value.message for w in words), str(err.value)
    line = _one_line_error(["check", str(path), "--no-estimate"], capsys)
    assert line.startswith(f"error: {path}: {key}: "), line


def test_the_limits_leave_the_boundary_values_accepted(tmp_path):
    """64 drawn outages, a 500 m lever arm, the coarsest accepted LSB, a roll period of exactly
    the sampling floor: legal."""
    for base, edits in (
        ("cruise-gnss-aided", [(GNSS_OUTAGE, _drawn_outages(MAX_DRAWN_OUTAGES))]),
        (
            "cruise-gnss-aided",
            [(GNSS_OUTAGE, GNSS_OUTAGE + '\nlever_arm = ["500 m", "0 m", "0 m"]')],
        ),
        ("cruise-tactical-mems", [('resolution = "0.1 urad"', 'resolution = "1 mrad"')]),
        (
            "cruise-sea-state-5",
            [
                (
                    'ship = "frigate"',
                    f'ship = "frigate"\nroll_period = "{MIN_UPDATES_PER_PERIOD * 2} ms"',
                )
            ],
        ),
    ):
        load_scenario(_write(tmp_path, base, edits))


class _Hang(Exception):
    pass


@pytest.fixture
def no_hang():
    """A FIFO read without a writer blocks forever: fail after 10 s instead of hanging the suite."""

    def alarm(*_):
        raise _Hang("blocked reading a non-regular file")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(10)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_as_the_scenario_is_refused(tmp_path, capsys, no_hang):
    path = tmp_path / "s.toml"
    os.mkfifo(path)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == "" and "not a regular file (a FIFO)" in err.value.message
    line = _one_line_error(["check", str(path), "--no-estimate"], capsys)
    assert line.startswith(f"error: {path}: cannot read file: not a regular file (a FIFO)"), line


def test_a_directory_as_the_scenario_is_refused(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.mkdir()
    line = _one_line_error(["check", str(path), "--no-estimate"], capsys)
    assert line.startswith(f"error: {path}: cannot read file: not a regular file (a directory)"), (
        line
    )


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_as_the_track_is_refused(tmp_path, capsys, no_hang):
    os.mkfifo(tmp_path / "track.csv")
    path = tmp_path / "s.toml"
    path.write_text('[run]\nduration = "30 s"\n[motion]\ntrack = "track.csv"\n')
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == "motion.track" and "not a regular file (a FIFO)" in err.value.message
    line = _one_line_error(["check", str(path), "--no-estimate"], capsys)
    assert line.startswith(f"error: {path}: motion.track: "), line
