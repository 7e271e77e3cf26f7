"""Every counter-RNG stream of the simulator, declared once: the kernels (kernels/imu.py,
kernels/aiding.py) and their numpy twins (engine/physics/draws.py, sea.py, philox.py) read their
stream words from this table, and the table asserts its own layout when it is imported.

A Philox4x32-10 counter is (step lo32, stream, ship lo32, ship hi32) under the run seed's key
(engine/physics/philox.py `draw_counter`); the 32-bit stream word is domain << 16 | draw, so a
domain holds 2^16 draw indices and each draw index is one Philox call (two normals by Box-Muller, or
two uniforms). A stream below is a run of `count` consecutive draw indices of one domain, counted
at `step`: "update" (the update index of the increments it perturbs), "fix" (the update count of
the aiding fix it perturbs), "knot" (the index of a flexure knot), or "0" (a per-ship constant,
drawn once at step 0). Per-ship constants drawn by `philox.standard_normals(seed, ships, domain,
n)` take the n normals of draws 0, 1, ... in pairs, so their `count` is ceil(n / 2).

Two streams never share a draw index of a domain (asserted below), so a term switched on or off
never changes the numbers of another, and a new stream is one line here."""

from __future__ import annotations

from dataclasses import dataclass

DRAWS_PER_DOMAIN = 1 << 16

# domain numbers (the high 16 bits of the stream word); 8 is unused. A slave IMU of transfer
# alignment draws every sensor stream as its own unit: slave s of ship i is the unit
# i + (s + 1) * SLAVE_UNIT (engine/physics/draws.py slave_units), beyond every ship id
DOMAINS = {
    "sensor_noise": 0,  # white noise of the gyro and accelerometer increments
    "ship_constants": 1,  # random-constant biases and scale factors
    "fleet_dispersion": 2,  # initial position and course of each ship
    "oscillation_phase": 3,  # phases of the oscillation sinusoids (sway_phase = "random")
    "sensor_terms": 4,  # per-ship constants of the datasheet terms (draws.SENSOR_TERM_DRAWS)
    "sensor_process": 5,  # driving noise of the Gauss-Markov and random-walk bias states
    "sea_phase": 6,  # phases of the [sea] wave components
    "aiding": 7,  # the aiding sources' noise and per-ship errors, drawn outages
    "initial_error": 9,  # the INS initialisation error
    "transfer": 10,  # transfer alignment: slave mountings, deck flexure, the master's link
}


@dataclass(frozen=True)
class Stream:
    """`count` consecutive draw indices of one domain from `first`, counted at `step`."""

    domain: str
    first: int
    count: int
    step: str  # "update", "fix", "knot" or "0"
    doc: str

    @property
    def word(self) -> int:
        """The stream word of the first draw index: DOMAINS[domain] << 16 | first."""
        return (DOMAINS[self.domain] << 16) | self.first


MAX_OSCILLATION_TERMS = 4096  # sinusoids of one scenario with drawn phases (one draw each)
MAX_SEA_COMPONENTS = 4096  # wave components of a [sea] (one draw each)
MAX_DRAWN_OUTAGES = 64  # drawn outage windows of a source (one draw each)
SLAVE_UNIT = 1 << 40  # unit id offset of each slave (ship ids stay below it: MAX_SHIPS)

STREAMS = {
    "gyro_noise": Stream(
        "sensor_noise", 0, 3, "update", "gyro white noise: x, y, z pairs (sub-samples 1, 2)"
    ),
    "accel_noise": Stream(
        "sensor_noise", 3, 3, "update", "accelerometer white noise, as the gyro's"
    ),
    "ship_constants": Stream(
        "ship_constants", 0, 6, "0", "12 normals: gyro bias, gyro scale, accel bias, accel scale"
    ),
    "dispersion": Stream(
        "fleet_dispersion", 0, 2, "0", "4 normals: latitude, longitude, course (the 4th unused)"
    ),
    "oscillation_phase": Stream(
        "oscillation_phase", 0, MAX_OSCILLATION_TERMS, "0", "one uniform per sinusoid"
    ),
    "sensor_terms": Stream(
        "sensor_terms", 0, 20, "0", "39 normals in the layout of draws.SENSOR_TERM_DRAWS"
    ),
    "gyro_process": Stream(
        "sensor_process",
        0,
        12,
        "update",
        "gyro Gauss-Markov +0..+5, random walk +6..+11 (kernels/imu.py PROCESS_STREAM_RW)",
    ),
    "accel_process": Stream(
        "sensor_process", 12, 12, "update", "accelerometer Gauss-Markov and random walk"
    ),
    "sea_phase": Stream(
        "sea_phase",
        0,
        MAX_SEA_COMPONENTS,
        "0",
        "per wave component: at step 0 its phase, at step 1 its frequency and in-sector direction "
        "uniforms, at step 2 its direction sector's order key (engine/physics/sea.py ship_draws)",
    ),
    "gnss_noise": Stream(
        "aiding", 0, 3, "fix", "GNSS position N, E, D and velocity N, E, D white noise"
    ),
    "body_velocity_noise": Stream(
        "aiding", 3, 2, "fix", "log / DVL white noise per body axis (3 of the 4 normals)"
    ),
    "depth_noise": Stream("aiding", 5, 1, "fix", "depth sensor white noise"),
    "body_velocity_errors": Stream(
        "aiding", 6, 2, "0", "log / DVL scale factor, misalignment x, y, z"
    ),
    "gnss_bias_start": Stream("aiding", 8, 2, "0", "GNSS position bias N, E, D at t = 0"),
    "gnss_bias_step": Stream(
        "aiding", 10, 2, "fix", "GNSS position bias driving noise N, E, D at each fix slot"
    ),
    "heading_noise": Stream("aiding", 12, 1, "fix", "heading reference white noise"),
    "heading_bias": Stream("aiding", 13, 1, "0", "heading reference constant bias"),
    "outage": Stream(
        "aiding",
        16,
        MAX_DRAWN_OUTAGES,
        "0",
        "drawn outage o: draw 16 + o, uniforms of its start and its duration",
    ),
    "initial_error": Stream(
        "initial_error", 0, 5, "0", "9 normals: attitude N, E, D, velocity, position"
    ),
    # transfer alignment: the unit is the slave's (SLAVE_UNIT above) except for the link
    "slave_mounting": Stream(
        "transfer", 0, 2, "0", "4 normals of a slave unit: mounting misalignment x, y, z"
    ),
    "flexure_start": Stream(
        "transfer", 2, 3, "0", "6 normals of a slave unit: stationary flexure angle, rate x, y, z"
    ),
    "flexure_drive": Stream(
        "transfer",
        5,
        3,
        "knot",
        "6 normals of a slave unit at each flexure knot (the knot index as the step): the exact "
        "discrete driving noise of angle and rate x, y, z",
    ),
    "link_noise": Stream(
        "transfer",
        8,
        3,
        "update",
        "6 normals of a ship at each link message (its update count as the step): velocity N, E, "
        "D and attitude N, E, D noise of what the master sends",
    ),
}


def stream(name: str) -> Stream:
    return STREAMS[name]


def word(name: str, offset: int = 0) -> int:
    """The stream word of draw `offset` of the named stream."""
    s = STREAMS[name]
    if not 0 <= offset < s.count:
        raise ValueError(f"stream {name!r}: draw {offset} outside its {s.count} draws")
    return s.word + offset


def domain(name: str) -> int:
    """The domain number of the named stream."""
    return DOMAINS[STREAMS[name].domain]


def _check_layout() -> None:
    assert len(set(DOMAINS.values())) == len(DOMAINS)
    assert all(0 <= d < 1 << 16 for d in DOMAINS.values())
    for name, s in STREAMS.items():
        assert s.domain in DOMAINS, name
        assert s.step in ("update", "fix", "knot", "0"), name
        assert s.count > 0 and 0 <= s.first and s.first + s.count <= DRAWS_PER_DOMAIN, name
    for a, sa in STREAMS.items():
        for b, sb in STREAMS.items():
            if a < b and sa.domain == sb.domain:
                apart = sa.first + sa.count <= sb.first or sb.first + sb.count <= sa.first
                assert apart, f"streams {a} and {b} share draws of domain {sa.domain}"
    # white_noise draws both triads' six streams in one normal_lanes6 from the gyro's
    assert STREAMS["accel_noise"].word == STREAMS["gyro_noise"].word + 3


_check_layout()
