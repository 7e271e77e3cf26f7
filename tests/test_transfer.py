"""Transfer alignment (kernels/transfer.py) against what must hold independently of the code:
an error-free slave on a rigid deck navigates on its own truth, a known misalignment is estimated
to within its reported sigma, the fleet NEES sits in its chi-square band, the yaw misalignment is
unobservable to velocity matching on a calm straight course, and any chunking gives the same
bits. The flexure process itself: tests/test_flexure.py."""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from fleetins.engine.fleet import Fleet
from fleetins.engine.physics.channels import (
    N_OUTPUT_CHANNELS,
    TRANSFER_ROWS,
    transfer_channels,
)
from fleetins.engine.runner import run_fleet
from fleetins.engine.scenario import ScenarioError, parse_scenario
from fleetins.engine.store import load_run

ARCMIN = math.radians(1.0 / 60.0)

SHIP = """
[run]
duration = "{duration}"
dt = "2 ms"
output_interval = "1 s"
vertical_channel = "truth"
[fleet]
ships = {ships}
seed = 2626
[initial]
latitude = "30 deg"
longitude = "120 deg"
course = "20 deg"
speed = "10 kn"
[[motion.segment]]
kind = "straight"
duration = "{duration}"
{motion}
[imu]
{master}
[transfer]
matching = "{matching}"
rate = "10 Hz"
master = "{master_kind}"
link_velocity_noise = "{v_noise}"
link_attitude_noise = "{a_noise}"
[[transfer.slave]]
name = "slave"
lever_arm = ["80 m", "10 m", "-12 m"]
mounting_sigma = "{mounting}"
static_flexure = "{static}"
{slave}
"""
ROLLING = """
[oscillation]
roll = [ { amplitude = "5 deg", period = "9 s" } ]
pitch = [ { amplitude = "2 deg", period = "7 s" } ]
yaw = [ { amplitude = "1 deg", period = "11 s" } ]
"""
SLAVE_SENSORS = """
[transfer.slave.gyro]
bias_sigma = "1 deg/h"
noise = "0.05 deg/sqrt(h)"
[transfer.slave.accel]
bias_sigma = "100 ug"
noise = "50 ug/sqrt(Hz)"
"""
FLEXURE = """
[transfer.slave.flexure]
sigma = "2 arcmin"
correlation_time = "2 s"
"""


def scenario(
    *,
    ships=8,
    duration="60 s",
    motion=ROLLING,
    master='grade = "navigation"',
    matching="velocity+attitude",
    master_kind="perfect",
    v_noise="0.01 m/s",
    a_noise="0.1 mrad",
    mounting="1 deg",
    static="0 arcmin",
    slave=SLAVE_SENSORS + FLEXURE,
):
    text = SHIP.format(**locals())
    return parse_scenario(text, "transfer.toml")


def slave_rows(sc):
    """{channel: (ships, epochs)} of slave 0 from one Fleet over the whole run."""
    fleet = Fleet(sc, 0, sc.ships, "cpu", truth="per-ship", chunk_epochs=sc.epochs)
    fleet.start()
    first = fleet.output.epochs.numpy()[:, :1].copy()
    fleet.advance(0, sc.steps)
    buf = np.concatenate([first, fleet.output.epochs.numpy()[:, : sc.epochs - 1]], axis=1)
    base = N_OUTPUT_CHANNELS
    rows = {}
    for name, k in TRANSFER_ROWS.items():
        if base + k < buf.shape[0]:
            rows[name] = buf[base + k].T  # (ships, epochs)
    return rows


def mean_nees_band(dof: int, ships: int, p: float = 0.99):
    lo = chi2.ppf((1 - p) / 2, dof * ships) / ships
    hi = chi2.ppf(1 - (1 - p) / 2, dof * ships) / ships
    return lo, hi


def test_error_free_slave_on_a_rigid_deck_navigates_on_its_own_truth():
    """Exact increments: a slave without sensor errors, mounting or flexure, started from a perfect
    master, follows the slave point's own truth (its attitude and the lever-arm velocity of a
    rolling, pitching, yawing ship, 80 m away, in the slave's own NED) for a minute; the filter,
    told link noise of 1e-6 m/s and 1e-8 rad, has nothing to correct. Measured: 2.9e-8 rad and
    3.1e-5 m/s, oscillating with the roll: what is left is the trajectory's lever-arm truth, first
    order in the NED turn over the arm (its velocity components are the centre's NED's; their
    frame's turn rate times the velocity, about 4e-6 m/s^2 here). Without the slave kernel's
    rigid_fix (the hull's one angular velocity, the specific force in the point's NED) this test
    sees 8e-6 rad and 1e-3 m/s; a missing lever-arm term (the tangential w' x l is 0.3 m/s^2
    here) would leave metres per second."""
    rows = slave_rows(
        scenario(mounting="0 deg", slave="", v_noise="1e-6 m/s", a_noise="1e-8 rad", ships=2)
    )
    att = np.abs(np.stack([rows[f"error/att_{a}"] for a in "ned"]))
    vel = np.abs(np.stack([rows[f"error/vel_{a}"] for a in "ned"]))
    assert att.max() < 6e-8, att.max()
    assert vel.max() < 6e-5, vel.max()


def test_known_misalignment_is_estimated_within_its_sigma():
    """Flexure and sensor noise off: a drawn 0.1 deg mounting misalignment per axis is estimated
    within its reported sigma (every ship and axis inside 4 sigma at every epoch after the first
    second, the RMS of error / sigma near 1) and converges to the truth (the sigma falls below
    0.01 arcmin in x, y and 0.05 arcmin in z within the minute). At 1 deg the same filter carries a
    linearisation transient (the slave INS starts 1 deg off, and its velocity error grows with the
    second-order terms of the attitude error): the NEES test below runs at 1 deg and starts after
    the first minute."""
    rows = slave_rows(
        scenario(slave="", v_noise="0.001 m/s", a_noise="0.01 mrad", ships=8, mounting="0.1 deg")
    )
    ratios = []
    for a in "xyz":
        err = rows[f"error/mis_{a}"][:, 1:]
        sig = rows[f"sigma/mis_{a}"][:, 1:]
        ratios.append(err / sig)
        limit = (0.01 if a != "z" else 0.05) * ARCMIN
        assert np.all(sig[:, -1] < limit), (a, sig[:, -1] / ARCMIN)
        true = rows[f"truth/mis_{a}"][:, -1]
        est = rows[f"estimate/mis_{a}"][:, -1]
        assert np.all(np.abs(est - true) < 4.0 * sig[:, -1])
    r = np.stack(ratios)
    assert np.abs(r).max() < 4.0, np.abs(r).max()
    assert 0.5 < np.sqrt(np.mean(r**2)) < 1.5, np.sqrt(np.mean(r**2))


@pytest.mark.parametrize(
    "matching, mounting",
    [("velocity+attitude", "1 deg"), ("velocity", "1 deg"), ("velocity+rate", "0.1 deg")],
)
def test_fleet_nees_in_band_after_the_first_minute_with_flexure(matching, mounting):
    """The world's flexure is the filter's model: the fleet-mean NEES of 21 states inside its 99%
    chi-square band at (nearly) every epoch after the first minute (the first seconds carry the
    linearisation transient of a 1 deg initial misalignment; rate matching, which sees the
    misalignment more slowly, keeps it longer and is tested at 0.1 deg), and the misalignment
    block's NEES likewise against 3 degrees of freedom."""
    ships = 24
    rows = slave_rows(scenario(ships=ships, duration="120 s", matching=matching, mounting=mounting))
    nees = rows["consistency/nees"][:, 60:].mean(axis=0)
    nees_mis = rows["consistency/nees_mis"][:, 60:].mean(axis=0)
    lo, hi = mean_nees_band(21, ships)
    inside = np.mean((nees > lo) & (nees < hi))
    assert inside >= 0.9, (inside, nees.min(), nees.max(), lo, hi)
    lo3, hi3 = mean_nees_band(3, ships)
    inside3 = np.mean((nees_mis > lo3) & (nees_mis < hi3))
    assert inside3 >= 0.9, (inside3, nees_mis.min(), nees_mis.max(), lo3, hi3)


def test_yaw_misalignment_unobservable_on_a_calm_straight_course():
    """Velocity matching without motion sees the tilt through gravity but not the misalignment
    about the vertical: its sigma stays near the prior while x, y converge; the roll and pitch of
    a sea (here sinusoids) make it converge."""
    calm = slave_rows(
        scenario(motion="", matching="velocity", slave=SLAVE_SENSORS, ships=4, duration="120 s")
    )
    prior = 60.0 * ARCMIN
    assert np.all(calm["sigma/mis_z"][:, -1] > 0.7 * prior), calm["sigma/mis_z"][:, -1] / ARCMIN
    for a in "xy":
        assert np.all(calm[f"sigma/mis_{a}"][:, -1] < 0.1 * prior)
    rolling = slave_rows(
        scenario(matching="velocity", slave=SLAVE_SENSORS, ships=4, duration="120 s")
    )
    assert np.all(rolling["sigma/mis_z"][:, -1] < 0.1 * prior), rolling["sigma/mis_z"][:, -1]


def test_transfer_store_is_chunking_invariant(tmp_path):
    """Same scenario and seed: the stored slave arrays and the recorded ships' transfer data are
    bit-identical whatever the shards and epoch chunks."""
    sc = scenario(ships=5, duration="12 s")
    runs = [
        load_run(
            run_fleet(
                sc,
                tmp_path / name,
                device="cpu",
                shard_ships=shard,
                epoch_chunk=chunk,
                record_imu=(1, 3),
                progress=False,
            )
        )
        for name, shard, chunk in (("a", 2, 4), ("b", 5, 7))
    ]
    names = [f"transfer/slave/{c.group}/{c.name}" for c in transfer_channels(True)]
    names += ["transfer/link/message"]
    names += [f"transfer/slave/imu/{n}" for n in ("dtheta", "dv_true", "flexure_rate")]
    for name in names:
        x, y = runs[0].read(name), runs[1].read(name)
        assert np.array_equal(x, y, equal_nan=True), name
    assert runs[0].read("transfer/slave/error/mis_x").shape == (5, 13)
    assert runs[0].read("transfer/link/message").shape == (2, 121, 13)


def test_replay_of_an_export_gives_the_run_s_filter_bit_for_bit(tmp_path):
    """The exported link messages and slave increments, replayed through the filter alone
    (engine/transfer.py replay_transfer), give the stored estimates and sigmas exactly; the CSV
    export names every column with its unit and times the rows."""
    from fleetins.engine.export_transfer import export_transfer
    from fleetins.engine.runner import scenario_for
    from fleetins.engine.transfer import replay_transfer

    sc = scenario(ships=3, duration="8 s")
    run_dir = run_fleet(sc, tmp_path / "r", device="cpu", record_imu=(2,), progress=False)
    export_transfer(run_dir, 2, "slave", tmp_path / "x.npz")
    data = np.load(tmp_path / "x.npz")
    run = load_run(run_dir)
    out = replay_transfer(
        scenario_for(run.meta), "slave", data["link"][None], data["dtheta"][None], data["dv"][None]
    )
    assert "estimate/mis_x" in out and "sigma/flex_rate_z" in out
    for name, value in out.items():
        assert np.array_equal(value[0], run.read(f"transfer/slave/{name}", 2)), name
    paths = export_transfer(run_dir, 2, "slave", tmp_path / "x.csv")
    link = np.loadtxt(tmp_path / "x.link.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "x.link.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t_s", "lat_rad", "lon_rad", "h_m"] and header[-1] == "w_ib_z_rad_s"
    assert np.array_equal(link[:, 1:], data["link"])
    assert np.allclose(link[:, 0], np.arange(81) * 0.1)
    flex = np.loadtxt(tmp_path / "x.flexure.csv", delimiter=",", skiprows=1)
    assert flex.shape == (4000, 7) and np.array_equal(flex[:, 1:4], data["flexure_angle"])
    info = (tmp_path / "x.csv.json").read_text()
    assert "true_constant_misalignment_rad" in info and paths[-1].name == "x.csv.json"


@pytest.mark.parametrize(
    "change, key",
    [
        (
            ('lever_arm = ["80 m", "10 m", "-12 m"]', 'lever_arm = ["600 m", "0 m", "0 m"]'),
            "transfer.slave[0].lever_arm",
        ),
        (('rate = "10 Hz"', 'rate = "3 Hz"'), "transfer.rate"),
        (
            ('link_velocity_noise = "0.01 m/s"', 'link_velocity_noise = "0 m/s"'),
            "transfer.link_velocity_noise",
        ),
        (('correlation_time = "2 s"', ""), "transfer.slave[0].flexure.correlation_time"),
        (
            ('mounting_sigma = "1 deg"', 'mounting_sigma = "20 deg"'),
            "transfer.slave[0].mounting_sigma",
        ),
        (('name = "slave"', 'name = "a/b"'), "transfer.slave[0].name"),
    ],
)
def test_bad_transfer_input_names_its_key(change, key):
    text = SHIP.format(
        duration="10 s",
        ships=2,
        motion="",
        master="",
        matching="velocity",
        master_kind="ins",
        v_noise="0.01 m/s",
        a_noise="0.1 mrad",
        mounting="1 deg",
        static="0 arcmin",
        slave=FLEXURE,
    )
    old, new = change
    assert old in text
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(text.replace(old, new), "bad.toml")
    assert exc.value.key == key, str(exc.value)


@pytest.mark.slow
def test_aided_master_with_modelled_master_error_keeps_the_nees_in_band():
    """A GNSS-aided master sends its own solution: its velocity error wanders (correlated over
    tens of seconds: here 0.007 m/s rms N and E, autocorrelation 0.4-0.5 at 60 s), so the filter
    models it as first-order Gauss-Markov states (transfer.master_velocity_correlation_time); with
    the vertical channel replaced by the truth the master's down error is 0 (a state of zero
    variance, out of the NEES): the fleet NEES of the 23 others stays in its band after the first
    minute (slow: the aided master's kernel compiles for minutes on a fresh machine)."""
    master = """grade = "navigation"
[[aiding]]
kind = "gnss"
rate = "1 Hz"
position_noise = ["2 m", "2 m", "4 m"]
velocity_noise = "0.05 m/s"
[filter]
states = 15
rate = "10 Hz"
"""
    text = SHIP.format(
        duration="180 s",
        ships=24,
        motion=ROLLING,
        master=master,
        matching="velocity+attitude",
        master_kind="ins",
        v_noise="0.01 m/s",
        a_noise="0.1 mrad",
        mounting="0.5 deg",
        static="0 arcmin",
        slave=SLAVE_SENSORS + FLEXURE,
    ).replace(
        'link_attitude_noise = "0.1 mrad"',
        'link_attitude_noise = "0.1 mrad"\n'
        'master_velocity_sigma = ["0.007 m/s", "0.007 m/s", "0 m/s"]\n'
        'master_velocity_correlation_time = "60 s"\nmaster_attitude_sigma = "10 arcsec"',
    )
    sc = parse_scenario(text, "aided-master.toml")
    assert sc.transfer.master_states
    fleet = Fleet(sc, 0, sc.ships, "cpu", truth="per-ship", chunk_epochs=sc.epochs)
    fleet.start()
    fleet.advance(0, sc.steps)
    buf = fleet.output.epochs.numpy()
    base = fleet.slaves.slaves[0].row0
    nees = buf[base + TRANSFER_ROWS["consistency/nees"], 60 : sc.epochs - 1].mean(axis=1)
    lo, hi = mean_nees_band(23, sc.ships)
    inside = np.mean((nees > lo) & (nees < hi))
    # measured: 87% of the epochs inside, the rest just below (18.2 against 19.6): the aided
    # master's error is only roughly first order
    assert inside >= 0.8 and nees.max() < hi, (inside, nees.min(), nees.max(), lo, hi)


def test_slave_true_increments_integrate_to_its_flexed_attitude(tmp_path):
    """The slave's error-free increments (rigid truth turned by the mounting plus the flexure's
    quadrature part) against an independent account of its attitude: the ship's truth attitude
    and position (trajectory truth, not the slave kernel), the constant misalignment and the
    recorded flexure angle compose C_s^i(t) = C_e^i(t) C_n^e(L, lambda) C_b^n C_c R(theta(t));
    the increments, integrated in numpy (quaternion products with the two-sample coning term),
    follow it over 10 s of rolling, pitching, yawing and a 2 arcmin / 2 s flexure to 2e-9 rad
    (a rigid deck: to rounding). The hull is one rigid body with one angular velocity: the slave
    point's lever-arm truth keeps the centre's attitude and the point's transport rate, which the
    slave kernel corrects (kernels/transfer.py rigid_fix); without it this test saw 8.5e-7 rad."""
    from fleetins.engine.fleet import truth_blocks
    from fleetins.engine.physics.attitude import dcm_from_quat, quat_from_rotvec, quat_mul

    sc = scenario(ships=2, duration="10 s", static="2 arcmin")
    run = load_run(run_fleet(sc, tmp_path / "r", device="cpu", record_imu=(1,), progress=False))
    d = run.transfer_data("slave", 1)
    th = d["dtheta_true"].reshape(-1, 2, 3)
    phi = th[:, 0] + th[:, 1] + (2.0 / 3.0) * np.cross(th[:, 0], th[:, 1])
    q = np.array([0.0, 0.0, 0.0, 1.0])
    integrated = [q]
    for p in phi:
        q = quat_mul(q, quat_from_rotvec(p))
        integrated.append(q / np.linalg.norm(q))
    integrated = dcm_from_quat(np.array(integrated))  # C_s(t_k)^s(0), k = 0 .. steps
    truth = next(truth_blocks(sc, ship=1, every=2))  # the ship at every update end
    lat, lon, t = truth["lat"], truth["lon"], truth["t"]
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    c_ne = np.stack(
        [
            np.stack([-sl * co, -so, -cl * co], -1),
            np.stack([-sl * so, co, -cl * so], -1),
            np.stack([cl, np.zeros_like(cl), -sl], -1),
        ],
        -2,
    )
    w = 7.292115e-5 * t
    c_ei = np.zeros((len(t), 3, 3))
    c_ei[:, 0, 0], c_ei[:, 0, 1], c_ei[:, 1, 0], c_ei[:, 1, 1] = (
        np.cos(w),
        -np.sin(w),
        np.sin(w),
        np.cos(w),
    )
    c_ei[:, 2, 2] = 1.0
    mis = np.array([run.read(f"transfer/slave/truth/mis_{a}", (1, 0)) for a in "xyz"])
    theta = np.vstack([[0.0, 0.0, 0.0], d["flexure_angle"]])
    theta[0] = [run.read(f"transfer/slave/truth/flex_{a}", (1, 0)) for a in "xyz"]
    c_sb = dcm_from_quat(quat_mul(quat_from_rotvec(mis), quat_from_rotvec(theta)))
    c_si = c_ei @ c_ne @ dcm_from_quat(truth["quat"]) @ c_sb
    relative = np.swapaxes(c_si[:1], 1, 2) @ c_si  # C_s(t_k)^s(0) from the truth
    diff = np.swapaxes(relative, 1, 2) @ integrated
    angle = 0.5 * np.stack(
        [
            diff[:, 2, 1] - diff[:, 1, 2],
            diff[:, 0, 2] - diff[:, 2, 0],
            diff[:, 1, 0] - diff[:, 0, 1],
        ]
    )
    flexure_step = np.abs(np.diff(theta, axis=0)).max()
    # measured: 7.2e-10 rad (with the flexure; 3.6e-14 on a rigid deck)
    assert np.abs(angle).max() < 2e-9, (np.abs(angle).max(), flexure_step)
    assert flexure_step > 1e-6


def _swept(sweep: str, slave: str = "") -> str:
    text = SHIP.format(
        duration="10 s",
        ships=4,
        motion="",
        master="",
        matching="velocity",
        master_kind="perfect",
        v_noise="0.01 m/s",
        a_noise="0.1 mrad",
        mounting="1 deg",
        static="0 arcmin",
        slave=slave,
    )
    return text + sweep


def test_a_sweep_over_the_matching_gives_each_block_its_matching():
    sc = parse_scenario(
        _swept('[sweep]\nkey = "transfer.matching"\nvalues = ["velocity", "velocity+attitude"]\n'),
        "swept.toml",
    )
    blocks = sc.sweep.scenarios
    assert [b.transfer.matching for b in blocks] == ["velocity", "velocity+attitude"]
    assert sc.sweep.ships_per_value == 2
    assert sc.for_ships(2, 4).transfer.attitude_matching
    assert not sc.for_ships(0, 2).transfer.attitude_matching


def test_a_sweep_that_changes_the_slaves_store_layout_is_refused_naming_the_key():
    text = _swept(
        '[sweep]\nkey = "transfer.slave[0].flexure_states"\nvalues = ["on", "off"]\n', FLEXURE
    )
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(text, "swept.toml")
    message = str(exc.value)
    assert exc.value.key == "sweep.key" and "\n" not in message
    assert 'transfer.slave[0].flexure_states = "off"' in message
    assert "flexure states off against on" in message and "store layout" in message
    # the same sweep without flexure changes nothing the store holds (no flexure to model)
    sc = parse_scenario(
        _swept('[sweep]\nkey = "transfer.slave[0].flexure_states"\nvalues = ["on", "off"]\n'),
        "swept.toml",
    )
    assert [b.transfer.slaves[0].flexure_states for b in sc.sweep.scenarios] == [False, False]


def test_one_message_layout():
    """The link's columns as the kernels write them and as the store and the export name them."""
    from fleetins.engine.store import TRANSFER_LINK_COLUMNS
    from fleetins.kernels import fleet

    assert fleet.LINK_SENT == len(TRANSFER_LINK_COLUMNS) == fleet.LINK_TRUE_VEL_ERROR
    assert TRANSFER_LINK_COLUMNS[fleet.LINK_VEL] == "vel_n_m_s"
    assert TRANSFER_LINK_COLUMNS[fleet.LINK_Q] == "q_x"
    assert TRANSFER_LINK_COLUMNS[fleet.LINK_RATE] == "w_ib_x_rad_s"
