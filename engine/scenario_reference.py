"""The scenario reference (docs/SCENARIOS.md), generated from the keys the parser itself reads
(`scenario.schema`) and the descriptions below; the suite checks that every key has a description,
no description names a key the parser does not read, and the committed file equals the generated
one.

    python -m fleetins.engine.scenario_reference > docs/SCENARIOS.md
"""

from __future__ import annotations

from . import units
from .grades import GRADES
from .scenario import MAX_MISALIGNMENT, MAX_SEGMENTS, MAX_TERMS, SWEEP_FIXED, schema

_TERM = (
    "amplitude of the sinusoid (A in mean + sum A cos(omega t + phase))",
    "its period (give period or frequency)",
    "its phase at t = 0",
    "its frequency (give period or frequency)",
)
_CHANNEL = {
    "roll": "roll (about the bow axis)",
    "pitch": "pitch",
    "yaw": "yaw, added to the course",
    "surge": 'surge displacement (along the bow, or along the track for velocity_model = "course")',
    "sway": "sway displacement (starboard)",
    "heave": "heave displacement (down)",
}

DESCRIPTIONS = {
    "run": "how the run is timed and integrated",
    "run.dt": "strapdown update interval T; the IMU delivers two sub-sample increments of T/2 per update",
    "run.output_interval": "interval of the stored epochs (a whole multiple of dt)",
    "run.duration": "simulated time (a whole multiple of output_interval); `--duration` overrides it",
    "run.name": "name of the run (default: the file name without .toml); default run directory runs/<name>",
    "run.description": "free text shown as the scenario's own description",
    "run.algorithm": "strapdown algorithm: the seed's two-sample coning/sculling, or high-order (fourth order in "
    "the body and navigation-frame terms; `three-sample`, its former name, is accepted)",
    "run.vertical_channel": "height channel: replaced by the truth each update (an external height reference, "
    "marine practice), free (pure inertial, unstable) or held at the initial height",
    "fleet": "the ships and their randomness",
    "fleet.ships": "number of ships (1 .. 2**31 - 1); `--ships` overrides it",
    "fleet.seed": "64-bit run seed of every random number (noise, constants, dispersion); `--seed` overrides it",
    "fleet.sway_phase": "[oscillation] phases: as written for every ship, or drawn uniformly per ship (a [sea]'s "
    "phases: sea.phases)",
    "fleet.course_sigma": "1-sigma of each ship's initial course about initial.course",
    "fleet.position_sigma": "1-sigma of each ship's initial north and east position about initial.latitude/longitude",
    "initial": "where and how the fleet starts",
    "initial.latitude": "initial latitude (|latitude| <= 89 deg: the NED mechanization breaks down at the poles)",
    "initial.longitude": "initial longitude (-180 deg to 360 deg)",
    "initial.height": "initial height above the WGS-84 ellipsoid (|h| <= 10 km)",
    "initial.course": "initial course over ground (0 = north, 90 deg = east)",
    "initial.speed": "initial speed over ground",
    "motion": "the mean motion: a chain of segments, or a track (motion.track or [[motion.waypoint]])",
    "motion.transition": "smooth joins of the segments: each change of acceleration and turn rate blended by a "
    "quintic smoothstep over this time centred on the segment boundary (over [0, T] at t = 0), "
    "so specific force and body rate stay continuous, the speed and course after it those of "
    "the steps; 0 keeps the steps (a whole multiple of dt, at most each segment's length)",
    "motion.track": "CSV file of a voyage (path relative to the scenario file): a header naming the columns "
    "time_s, latitude_deg, longitude_deg, optionally speed_m_s (read, not used) and heading_deg "
    "(the hull heading; else the course over ground), '#' comment lines; the ship follows a C2 "
    "cubic spline through the points in time (engine/physics/track.py), starting at the first "
    "point; times rounded to whole multiples of dt; no segments, initial position, course or "
    "speed with it",
    "motion.waypoint": "waypoints of a track, in order (the first is the start): straight rhumb-line legs at the "
    "legs' speeds, each corner rounded by a circular arc at waypoint_turn_rate, made a C2 cubic "
    "spline in time like motion.track (knots every 30 s along the legs, at most 5 s on the "
    "arcs)",
    "motion.waypoint_turn_rate": "turn rate of the arcs that round a waypoint track's corners (radius = the mean "
    "speed of the two legs / this rate)",
    "motion.waypoint[].latitude": "waypoint latitude",
    "motion.waypoint[].longitude": "waypoint longitude",
    "motion.waypoint[].speed": "speed of the leg arriving at this waypoint (not on the first)",
    "motion.velocity_model": "ground velocity: along the course over ground, or the seed's eq. 4 V^n = C_b^n V^b "
    "(the track swings with the attitude)",
    "motion.segment": f"segments flown in order (at most {MAX_SEGMENTS}); after the last one the ship goes straight on",
    "motion.segment[].kind": "moored (speed 0), straight (hold course and speed), accelerate (along the track), "
    "speed (change speed to a value), turn (by an angle or to a course), or zigzag",
    "motion.segment[].duration": "segment length (a whole multiple of dt); a speed or turn segment may give the "
    "change and its rate instead (its duration is then rounded to whole updates and "
    "the rate adjusted so the change is exact)",
    "motion.segment[].acceleration": "along-track acceleration (accelerate and turn segments); for a speed segment "
    "the rate of the speed change (or give duration)",
    "motion.segment[].speed": "speed a speed segment changes to",
    "motion.segment[].turn": "total course change of a turn segment (with duration or turn_rate; its sign is "
    "the side, + to starboard)",
    "motion.segment[].turn_rate": "course rate of a turn segment (with duration: signed; with turn or to_course: "
    "its magnitude); for a zigzag the rate of every leg",
    "motion.segment[].to_course": "course a turn segment turns to (from the nominal course: initial.course and "
    "the turns before it)",
    "motion.segment[].direction": "which way a to_course turn goes",
    "motion.segment[].angle": "zigzag: heading switch angle about the base course (IMO MSC.137(76) zig-zag "
    "pattern, kinematic: no overshoot)",
    "motion.segment[].legs": "zigzag: number of heading switches at +-angle; a last leg returns to the base course",
    "motion.segment[].first": "zigzag: side of the first swing",
    "oscillation": f"angular and linear sway on top of the mean motion (seed eq. 2), at most {MAX_TERMS} terms "
    "per channel",
    "oscillation.roll_mean": "mean roll",
    "oscillation.pitch_mean": "mean pitch",
    "oscillation.yaw_mean": "mean yaw offset from the course",
    **{f"oscillation.{ch}": f"sinusoids of the {what}" for ch, what in _CHANNEL.items()},
    **{
        f"oscillation.{ch}[].{key}": text
        for ch in _CHANNEL
        for key, text in zip(("amplitude", "period", "phase", "frequency"), _TERM)
    },
    "imu.lever_arm": "IMU position from the centre of rotation in body axes (forward, starboard, down); the "
    "stored truth is then the IMU point's (what the INS navigates): it starts at C_b^n l from "
    "initial.latitude/longitude (or the track), which are the centre of rotation's",
    "sea": "an irregular sea (engine/physics/sea.py: spectra, sea-state codes and response operators with their "
    "sources): a sum of wave components with random phases per ship, realised in the kernels as a C2 quintic "
    "spline through the exact sum at knots; its motion adds to [oscillation]'s (which may be given too)",
    "sea.spectrum": "wave spectrum: JONSWAP or Pierson-Moskowitz / ITTC two-parameter (DNV-RP-C205 sec. 3.5.5), "
    "in significant wave height and peak period",
    "sea.sea_state": "WMO sea-state code 0-8 (code table 3700): Hs the middle of its range, Tp the most probable "
    "modal period of the NATO North Atlantic table (Bales, Lee & Voelker 1981; STANAG 4194); give this or "
    "significant_wave_height",
    "sea.significant_wave_height": "significant wave height Hs = 4 sqrt(m0) (or give sea_state)",
    "sea.peak_period": "peak period Tp (required with significant_wave_height; overrides the sea_state's)",
    "sea.gamma": "JONSWAP peak enhancement factor (1 to 10; 1 is Pierson-Moskowitz)",
    "sea.relative_heading": "direction the waves travel towards, from the bow, positive to starboard: 180 deg "
    "head seas, 90 deg beam seas from port, 0 following seas (held for the whole run)",
    "sea.spreading": "directional spreading about relative_heading: none (long-crested), cos2 (ITTC 2/pi cos^2) or "
    "cos-2s (Longuet-Higgins cos^2s of half the angle); a spread sea needs more components",
    "sea.spreading_exponent": "s of the cos-2s spreading",
    "sea.components": "wave components (equal-energy frequency bins; 1 .. 1024); each drives all six channels",
    "sea.phases": "component phases: drawn per ship (Philox domain 6), or the fleet takes ship 0's (one "
    "trajectory: the truth can be shared)",
    "sea.knot_interval": "knot spacing of the spline truth (a whole multiple of dt, <= 1/8 of the shortest "
    "encounter period); default the largest multiple of dt within 0.1 s and that limit",
    "sea.ship": "hull preset: frigate (120 m x 14 m x 4.5 m, GM 1.2 m) or small (30 m x 7 m x 2.2 m, GM 0.9 m), "
    "roll damping ratio 0.1",
    "sea.length": "hull length (replaces the preset's): heave, pitch and yaw average the wave over it",
    "sea.beam": "beam (replaces the preset's): roll's wave-slope average and the IMO roll period",
    "sea.draft": "draft (replaces the preset's): the Smith factor exp(-k T) and the IMO roll period",
    "sea.metacentric_height": "metacentric height GM (replaces the preset's): the IMO roll period",
    "sea.roll_period": "natural roll period (default: IMO 2008 IS Code T = 2 C B / sqrt(GM) of the hull)",
    "sea.roll_damping": "roll damping ratio zeta of the one-degree-of-freedom roll oscillator (0 < zeta <= 1)",
    "imu": "the sensors: [imu.gyro] and [imu.accel], each a triad on the body axes (FRD). Every term has one "
    "canonical snake_case key; the aliases beside it (MATLAB gyroparams/accelparams names) mean the same "
    "term, and a table may give a term under one spelling only",
    "imu.grade": f"class preset of both triads ({', '.join(GRADES)}): fills every term the triad tables do not "
    "set (values and their datasheet/textbook sources in engine/grades.py); any key written in a table "
    "overrides the preset's value of that term",
    "imu.gyro": "gyro triad: measured increment = (1 + scale factor)(true increment + bias h + noise); with any of "
    "the terms after `noise`, the full model of kernels/imu.py: out = (1 + dK)((I + M) d + b h + n + "
    "G dv + int b_GM + int b_RW) + (a/2)|.|, quantized with the residual carried",
    "imu.accel": "accelerometer triad, same model as the gyros (without g-sensitivity)",
    **{
        f"imu.{s}.grade": f"class preset of this triad ({', '.join(GRADES)}; default: [imu] grade), overridable "
        "per term"
        for s in ("gyro", "accel")
    },
    **{
        f"imu.{s}.bias_instability": "bias instability: stationary 1-sigma of a first-order Gauss-Markov bias "
        "(exact discrete form over each sub-interval, exact integral into the increment); "
        "its Allan deviation peaks at 0.617 of it near 1.89 correlation times, so a "
        "datasheet Allan floor B means B/0.617. MATLAB's BiasInstability is read as "
        "this sigma"
        for s in ("gyro", "accel")
    },
    **{
        f"imu.{s}.bias_correlation_time": "correlation time of the Gauss-Markov bias (> 0; required where "
        "bias_instability is set)"
        for s in ("gyro", "accel")
    },
    **{
        f"imu.{s}.bias_instability_start": "Gauss-Markov state at t = 0: drawn per ship from its stationary "
        "N(0, sigma^2), or zero"
        for s in ("gyro", "accel")
    },
    "imu.gyro.random_walk": "rate random walk K (Allan slope +1/2, sigma(tau) = K sqrt(tau/3)); the walk starts at 0",
    "imu.accel.random_walk": "acceleration random walk (Allan slope +1/2); the walk starts at 0",
    **{
        f"imu.{s}.scale_factor_asymmetry": "scale-factor asymmetry a = (K+ - K-)/K, fixed part: the scale is "
        "1 + scale_factor + a/2 for positive and 1 + scale_factor - a/2 for "
        "negative input (applied to each sub-interval increment)"
        for s in ("gyro", "accel")
    },
    **{
        f"imu.{s}.scale_factor_asymmetry_sigma": "1-sigma of each ship's random-constant asymmetry"
        for s in ("gyro", "accel")
    },
    **{
        f"imu.{s}.misalignment": "misalignment / non-orthogonality, fixed part: the small-angle 3x3 matrix M of "
        "sensed = (I + M) true (row: sensor axis, column: body axis; M_xy is the x sensor's "
        f"sensitivity to the body y axis), every entry within {MAX_MISALIGNMENT:g} "
        "(the diagonal normally 0: it adds to the scale factor). MATLAB's AxesMisalignment "
        "is the full matrix I + M in %, 100 % on the diagonal"
        for s in ("gyro", "accel")
    },
    **{
        f"imu.{s}.misalignment_sigma": "1-sigma of each ship's random misalignment: one value for every "
        "off-diagonal entry, or a 3x3 array"
        for s in ("gyro", "accel")
    },
    "imu.gyro.resolution": "quantization: LSB of an output angle increment (or a rate LSB, (rad/s)/LSB as MATLAB's "
    "Resolution, times T/2); the residual below one LSB is carried to the next sample, so "
    "the sum of the outputs tracks the sum of the increments within LSB/2",
    "imu.accel.resolution": "quantization: LSB of an output velocity increment (or an acceleration LSB, "
    "(m/s^2)/LSB as MATLAB's Resolution, times T/2); the residual is carried as for the gyros",
    "imu.gyro.g_sensitivity": "g-sensitivity G, fixed part: gyro rate bias G f for specific force f (a 3x3 "
    "matrix, or one value / three values for its diagonal, as MATLAB's AccelerationBias)",
    "imu.gyro.g_sensitivity_sigma": "1-sigma of each ship's random g-sensitivity (one value / three values: the "
    "diagonal; or a 3x3 array)",
    **{
        f"imu.{s}.bias": f"constant {what} bias, fixed part (one value for x, y, z or an array of three)"
        for s, what in (("gyro", "gyro"), ("accel", "accelerometer"))
    },
    **{
        f"imu.{s}.bias_sigma": "1-sigma of each ship's random-constant bias, added to the fixed part"
        for s in ("gyro", "accel")
    },
    **{f"imu.{s}.scale_factor": "scale-factor error, fixed part" for s in ("gyro", "accel")},
    **{
        f"imu.{s}.scale_factor_sigma": "1-sigma of each ship's random-constant scale-factor error"
        for s in ("gyro", "accel")
    },
    "sweep": "a parameter swept across the fleet: the ships split into contiguous blocks, one per value (ships "
    "[i n, (i + 1) n) run values[i], n = ships_per_value), each block the scenario with the key(s) set to "
    "that value and validated as if written in the file; every ship keeps the randomness of its own ship "
    "id, so its results are those of a run of that value alone that holds the same ship id. The report "
    "adds a sweep page and sweep.csv (each value's final CEP, R95 and other headline errors, and its own "
    "linear theory)",
    "sweep.key": "the dotted scenario key swept (`imu.gyro.bias_instability`, `imu.grade`, `initial.speed`, "
    "`oscillation.roll[0].amplitude`, any value key of the tables above, or a whole array of tables such "
    "as `motion.segment`: each value is then the array), or an array of keys swept together (zipped); "
    "not " + ", ".join(SWEEP_FIXED) + " (every ship of a run shares them)",
    "sweep.values": "the values, each written as the key itself takes it (a quantity string, a string choice, "
    "an array of three...); with an array of keys each value is an array of one value per key",
    "sweep.ships_per_value": "ships of each value's block; fleet.ships (or `--ships`, which replaces it) must "
    "then be this times the number of values, or is set to it where not written",
    "imu.gyro.noise": "white-noise density (angle random walk); per sub-sample sigma = noise sqrt(T/2)",
    "imu.accel.noise": "white-noise density (velocity random walk); per sub-sample sigma = noise sqrt(T/2)",
    "initial_error": "each ship's INS initialisation error, drawn per ship and axis from N(0, sigma^2) (counter "
    "RNG domain 9); without the table the INS starts exactly at the truth",
    "initial_error.attitude": "1-sigma of the attitude error phi about north, east, down (C_nav = (I - [phi x]) "
    "C_true)",
    "initial_error.velocity": "1-sigma of the north, east, down velocity error (down: kept only with "
    'run.vertical_channel = "free")',
    "initial_error.position": "1-sigma of the north, east, down position error (down: kept only with "
    'run.vertical_channel = "free")',
    "aiding": "aiding sources; with a [filter] each fix is a Kalman measurement update (kernels/filter.py), with a "
    "[damping] the log / dvl and depth readings are the references of its loops (no gnss)",
    "aiding[].kind": "the source (truth plus white noise, counter RNG domain 7): 'gnss' position and velocity "
    "fixes in NED (of the antenna, optional bias); 'log' (forward) or 'dvl' (three body axes) "
    "velocity over ground of the sensor's own point, with a per-ship scale factor and "
    "misalignment; 'depth' of the IMU point (needs run.vertical_channel = \"free\"); 'heading' "
    "(gyrocompass or magnetic compass: heading plus a per-ship constant bias and white noise); one "
    "source of each kind at most (one log or dvl)",
    "aiding[].rate": "fix rate; its interval must be a whole multiple of run.dt and (with a [filter]) of the "
    "filter's propagation interval",
    "aiding[].position_noise": "1-sigma of the north, east, down position noise (> 0); absent: position not measured",
    "aiding[].velocity_noise": "gnss: 1-sigma of the north, east, down velocity noise (> 0), absent: velocity not "
    "measured; log / dvl (required): 1-sigma of the white noise per body axis (forward, "
    "starboard, down)",
    "aiding[].axes": "log / dvl: the body axes measured, 'forward' or 'xyz' (a log: 'forward' only)",
    "aiding[].scale_factor_sigma": "log / dvl: 1-sigma of the per-ship scale-factor error (counter RNG domain 7, "
    "drawn once per ship; not a filter state)",
    "aiding[].misalignment_sigma": "log / dvl: 1-sigma of the per-ship misalignment of the sensor axes, each axis "
    "(small angles; not a filter state)",
    "aiding[].lever_arm": "log / dvl: the sensor from the IMU, body axes (it measures the velocity of its own "
    "point, C_n^b v + w_eb^b x l); gnss: the antenna from the IMU, body axes (the fix is the "
    "antenna's position, IMU + C_b^n l, and velocity, v + C_b^n (w_eb^b x l))",
    "aiding[].depth_noise": "depth (required): 1-sigma of the depth noise (> 0)",
    "aiding[].position_bias_sigma": "gnss: 1-sigma of the per-ship position bias N, E, D (counter RNG domain 7, "
    "draws 8-9 at step 0): the stationary sigma of a first-order Gauss-Markov "
    "bias, or the start of a random walk; the filter is told it as white noise "
    "(filter.position_noise defaults to the rss of position_noise and this)",
    "aiding[].position_bias_correlation_time": "gnss: correlation time of the Gauss-Markov bias, b(k+1) = a b(k) "
    '+ sqrt(1 - a^2) sigma w, a = exp(-fix interval / tau), or "inf": '
    "a random walk (draws 10-11 at each fix slot, outages included)",
    "aiding[].position_bias_random_walk": 'gnss, with position_bias_correlation_time = "inf": the random '
    "walk's driving noise N, E, D (the bias grows by this times the square "
    "root of the elapsed time)",
    "aiding[].heading_noise": "heading (required): 1-sigma of the white noise of a gyrocompass or magnetic "
    "compass heading (draw 12 at the fix's update)",
    "aiding[].heading_bias_sigma": "heading: 1-sigma of the per-ship constant heading bias (draw 13 at step 0; "
    "told to the filter as white noise, see filter.heading_noise)",
    "aiding[].start": "time of the first fix (fixes at start <= t <= stop)",
    "aiding[].stop": "time of the last fix (default: the end of the run; within the run)",
    "aiding[].outage": "windows without fixes, each within the run",
    "aiding[].outage[].start": "start of the outage (no fix at start <= t < start + duration); or give "
    "start_within",
    "aiding[].outage[].duration": "length of the outage; or give duration_within",
    "aiding[].outage[].start_within": "[lo, hi]: the start drawn per ship uniformly in it (counter RNG domain 7, "
    "draw 16 + the outage's index at step 0, first uniform; "
    "engine/parameters.py draw_outages)",
    "aiding[].outage[].duration_within": "[lo, hi]: the duration drawn per ship uniformly in it (the same draw's "
    "second uniform)",
    "filter": "the error-state Kalman filter, one per ship inside the fleet kernel, closed loop (its estimates "
    "correct the INS and the IMU increments); each key is the model the filter assumes, by default the "
    "scenario's own (set one to mis-tune the filter on purpose)",
    "filter.states": "15: attitude error, velocity error, position error (latitude, longitude, height), gyro bias, "
    "accelerometer bias",
    "filter.rate": "rate of the covariance propagation (discrete transition of the linear SINS error model)",
    "filter.gyro_noise": "assumed gyro angle random walk (default imu.gyro.noise)",
    "filter.accel_noise": "assumed accelerometer velocity random walk (default imu.accel.noise)",
    "filter.gyro_bias_sigma": "initial 1-sigma of the gyro bias (default: the rss of imu.gyro.bias and bias_sigma)",
    "filter.accel_bias_sigma": "initial 1-sigma of the accelerometer bias (default: the rss of imu.accel.bias and "
    "bias_sigma)",
    "filter.gyro_bias_drift": "assumed random walk of the gyro bias (process noise keeping the filter open; "
    "default 0)",
    "filter.accel_bias_drift": "assumed random walk of the accelerometer bias (default 0)",
    "filter.attitude_sigma": "initial 1-sigma of phi (N, E, D) (default initial_error.attitude)",
    "filter.velocity_sigma": "initial 1-sigma of the velocity error (default initial_error.velocity)",
    "filter.position_sigma": "initial 1-sigma of the position error N, E, D (default initial_error.position)",
    "filter.position_noise": "assumed GNSS position noise (default the aiding's position_noise)",
    "filter.velocity_noise": "assumed GNSS velocity noise (default the aiding's velocity_noise)",
    "filter.body_velocity_noise": "assumed log / dvl noise per body axis (default that aiding's velocity_noise)",
    "filter.depth_noise": "assumed depth noise (default the depth aiding's depth_noise)",
    "damping": "classical marine damping of the INS instead of a [filter] (exclusive with it; "
    "kernels/damping.py): a velocity-damped Schuler loop with the log or dvl [[aiding]] velocity as "
    "reference and/or a damped vertical channel with the depth [[aiding]] as height reference, each "
    "applied at its source's readings (the same sensor errors a filter would see); the store holds the "
    "error, truth and nav groups only",
    "damping.horizontal": "'on': Schuler damping, the difference INS minus log / dvl velocity (north, east) fed "
    "back into the velocity rate (gain k_v = 2 zeta r sqrt(g/R)) and the platform rate "
    "(k_p = r^2 - 1); needs a log or dvl source. A log's reference is its reading along the "
    "forward axis and zero starboard velocity",
    "damping.damping_ratio": "zeta of the damped Schuler loop s^2 + k_v s + r^2 g/R (> 0)",
    "damping.frequency_ratio": "r, the damped loop's natural frequency over the Schuler frequency (> 0; 1 keeps "
    "the 84 min period and feeds the velocity rate only; the steady velocity error under "
    "a constant reference error dv_r is (1 - 1/r^2) dv_r)",
    "damping.horizontal_off": "windows with the Schuler damping off (free-inertial), e.g. manoeuvres, each within "
    "the run",
    "damping.horizontal_off[].start": "start of the window (damping off at start <= t < start + duration)",
    "damping.horizontal_off[].duration": "length of the window",
    "damping.vertical": "'on': vertical channel damping on h_ins - h_ref with the depth sensor (needs a depth "
    "source and run.vertical_channel = 'free')",
    "damping.vertical_time_constant": "tau: the vertical loop's multiple root at -1/tau (third order k1 = 3/tau, "
    "k2 = 3/tau^2 + the gravity gradient, k3 = 1/tau^3; second order 2/tau, "
    "1/tau^2 + the gradient); at least 30 (third order) or 20 (second order) "
    "depth intervals, so that k1 T <= 0.1",
    "damping.vertical_order": "3: with an integral (a constant accelerometer bias leaves no height error), or 2 "
    "(height error nabla_U tau^2)",
    "filter.gnss_lever_arm": "assumed GNSS antenna lever arm in its measurement model, h(x) = p + C_b^n l and "
    "v + C_b^n (w_eb^b x l) (default the gnss aiding's lever_arm; 0 to ignore it)",
    "filter.heading_noise": "assumed heading-reference noise (default the rss of the heading aiding's "
    "heading_noise and heading_bias_sigma)",
    "filter.scale_factor_states": 'optional states after the 15 (default none): "gyro" the 3 gyro and '
    '"accel" the 3 accelerometer scale-factor errors (random constants, the dKg, dKa of '
    'engine/physics/linear_error.py), "log" the log / DVL scale-factor error, "log_misalignment" its '
    "3 misalignment angles (small rotation mu: the sensor reads (1 + s)(I - [mu x]) of "
    "the velocity; both need a log or dvl source); closed loop: the INS divides the increments by 1 + the "
    "estimate, the log's predicted reading is multiplied by it. Their estimates and sigmas are "
    "stored (estimate/ and sigma/ gyro_scale_x.., accel_scale_x.., log_scale, log_misalignment_x..)",
    "filter.gyro_scale_factor_sigma": "initial 1-sigma of the gyro scale-factor states (default the rss of "
    "imu.gyro.scale_factor and scale_factor_sigma; must be > 0 when the state is on)",
    "filter.accel_scale_factor_sigma": "initial 1-sigma of the accelerometer scale-factor states (default the rss of "
    "imu.accel.scale_factor and scale_factor_sigma)",
    "filter.log_misalignment_sigma": "initial 1-sigma per axis of the log / DVL misalignment states (default the "
    "log or dvl aiding's misalignment_sigma)",
    "filter.log_scale_factor_sigma": "initial 1-sigma of the log / DVL scale-factor state (default the log or dvl "
    "aiding's scale_factor_sigma)",
    "alignment": "alignment at the mooring before navigation (needs a [filter] and a first moored segment at least "
    "as long; replaces [initial_error]): coarse alignment in the inertial frame from the increments "
    "of the first `coarse` seconds (the specific force integrated in the body-inertial frame at half "
    "and all of it against its analytic value, TRIAD), then fine alignment by the filter with "
    "zero-velocity and known-position measurements at its propagation rate until `duration`",
    "alignment.duration": "end of the fine alignment (the navigation goes on from its result)",
    "alignment.coarse": "length of the coarse alignment (shorter than duration)",
    "alignment.velocity_noise": "assumed 1-sigma of the zero-velocity measurement (the sway it leaves out); "
    "default 0.01 m/s",
    "alignment.position_noise": "assumed 1-sigma of the known-position measurement; default 0.1 m",
    "alignment.level_sigma": "assumed 1-sigma of the coarse level error (the filter's P after the coarse step)",
    "alignment.heading_sigma": "assumed 1-sigma of the coarse heading error",
}

EXAMPLES = {
    "run.duration": "1450 s",
    "run.output_interval": "1 s",
    "run.name": "seed-paper",
    "run.description": "Moored in a light swell",
    "fleet.ships": 400,
    "fleet.seed": 20140313,
    "fleet.course_sigma": "2 deg",
    "fleet.position_sigma": "100 m",
    "initial.latitude": "36 deg",
    "initial.longitude": "120 deg",
    "initial.height": "0 m",
    "initial.course": "90 deg",
    "initial.speed": "16 kn",
    "motion.segment[].kind": "turn",
    "motion.segment[].duration": "180 s",
    "motion.segment[].acceleration": "1.5 m/s^2",
    "motion.segment[].turn": "90 deg",
    "motion.segment[].turn_rate": "0.5 deg/s",
    "oscillation.roll_mean": "0 deg",
    "motion.segment[].speed": "10 kn",
    "motion.segment[].to_course": "180 deg",
    "motion.segment[].angle": "10 deg",
    "motion.segment[].legs": 4,
    "motion.transition": "10 s",
    "motion.track": "logged-voyage.csv",
    "motion.waypoint[].latitude": "54.4 deg",
    "motion.waypoint[].longitude": "10.2 deg",
    "motion.waypoint[].speed": "12 kn",
    "imu.lever_arm": "10 m",
    "motion.waypoint_turn_rate": "1 deg/s",
    "oscillation.pitch_mean": "0 deg",
    "oscillation.yaw_mean": "0 deg",
    **{
        f"oscillation.{ch}[].amplitude": "5 deg" if ch in ("roll", "pitch", "yaw") else "1 m"
        for ch in _CHANNEL
    },
    **{f"oscillation.{ch}[].period": "8 s" for ch in _CHANNEL},
    **{f"oscillation.{ch}[].phase": "pi/3 rad" for ch in _CHANNEL},
    **{f"oscillation.{ch}[].frequency": "0.125 Hz" for ch in _CHANNEL},
    "sea.sea_state": 5,
    "sea.significant_wave_height": "3.25 m",
    "sea.peak_period": "9.7 s",
    "sea.gamma": 3.3,
    "sea.relative_heading": "135 deg",
    "sea.spreading_exponent": 2.0,
    "sea.components": 32,
    "sea.knot_interval": "0.1 s",
    "sea.length": "120 m",
    "sea.beam": "14 m",
    "sea.draft": "4.5 m",
    "sea.metacentric_height": "1.2 m",
    "sea.roll_period": "10 s",
    "sea.roll_damping": 0.1,
    "imu.gyro.bias": "0.01 deg/h",
    "imu.gyro.bias_sigma": "0.005 deg/h",
    "imu.gyro.noise": "0.001 deg/sqrt(h)",
    "imu.accel.bias": "25 ug",
    "imu.accel.bias_sigma": "25 ug",
    "imu.accel.noise": "10 ug/sqrt(Hz)",
    "imu.gyro.scale_factor": "5 ppm",
    "imu.accel.scale_factor": "50 ppm",
    "imu.gyro.scale_factor_sigma": "5 ppm",
    "imu.accel.scale_factor_sigma": "50 ppm",
    "imu.grade": "navigation",
    "imu.gyro.grade": "tactical",
    "imu.accel.grade": "tactical",
    "imu.gyro.bias_instability": "0.003 deg/h",
    "imu.accel.bias_instability": "10 ug",
    "imu.gyro.bias_correlation_time": "3600 s",
    "imu.accel.bias_correlation_time": "3600 s",
    "imu.gyro.random_walk": "0.0005 deg/h/sqrt(h)",
    "imu.accel.random_walk": "1 ug/sqrt(h)",
    "imu.gyro.scale_factor_asymmetry": "2 ppm",
    "imu.accel.scale_factor_asymmetry": "20 ppm",
    "imu.gyro.scale_factor_asymmetry_sigma": "2 ppm",
    "imu.accel.scale_factor_asymmetry_sigma": "20 ppm",
    "imu.gyro.misalignment": "10 urad",
    "imu.accel.misalignment": "10 arcsec",
    "imu.gyro.misalignment_sigma": "5 arcsec",
    "initial_error.attitude": "20 arcsec",
    "initial_error.velocity": "0.05 m/s",
    "initial_error.position": "5 m",
    "aiding[].kind": "gnss",
    "aiding[].rate": "1 Hz",
    "aiding[].position_noise": "2 m",
    "aiding[].velocity_noise": "0.05 m/s",
    "aiding[].start": "0 s",
    "aiding[].stop": "3600 s",
    "aiding[].outage[].start": "1800 s",
    "aiding[].outage[].duration": "300 s",
    "aiding[].outage[].start_within": '["1800 s", "2400 s"]',
    "aiding[].outage[].duration_within": '["200 s", "400 s"]',
    "aiding[].position_bias_sigma": "1 m",
    "aiding[].position_bias_correlation_time": "600 s",
    "aiding[].position_bias_random_walk": "0.5 m/sqrt(h)",
    "aiding[].heading_noise": "0.1 deg",
    "aiding[].heading_bias_sigma": "0.05 deg",
    "filter.gnss_lever_arm": "20 m",
    "filter.heading_noise": "0.1 deg",
    "filter.scale_factor_states": '["accel", "gyro"]',
    "filter.gyro_scale_factor_sigma": "50 ppm",
    "filter.accel_scale_factor_sigma": "100 ppm",
    "filter.log_scale_factor_sigma": "0.5 %",
    "filter.log_misalignment_sigma": "1 mrad",
    "damping.damping_ratio": 0.5,
    "damping.frequency_ratio": 1.0,
    "damping.horizontal_off[].start": "1800 s",
    "damping.horizontal_off[].duration": "180 s",
    "damping.vertical_time_constant": "100 s",
    "damping.vertical_order": 3,
    "filter.states": 15,
    "filter.rate": "10 Hz",
    "filter.gyro_noise": "0.002 deg/sqrt(h)",
    "filter.accel_noise": "10 ug/sqrt(Hz)",
    "filter.gyro_bias_sigma": "0.005 deg/h",
    "filter.accel_bias_sigma": "25 ug",
    "filter.gyro_bias_drift": "0.0001 deg/h/sqrt(h)",
    "filter.accel_bias_drift": "1 ug/sqrt(h)",
    "filter.attitude_sigma": "1 arcmin",
    "filter.velocity_sigma": "0.1 m/s",
    "filter.position_sigma": "10 m",
    "filter.position_noise": "3 m",
    "filter.velocity_noise": "0.1 m/s",
    "alignment.duration": "900 s",
    "alignment.coarse": "60 s",
    "alignment.velocity_noise": "0.01 m/s",
    "alignment.position_noise": "0.1 m",
    "alignment.level_sigma": "0.1 deg",
    "alignment.heading_sigma": "2 deg",
    "imu.accel.misalignment_sigma": "20 urad",
    "imu.gyro.resolution": "0.1 urad",
    "imu.accel.resolution": "0.05 mm/s",
    "imu.gyro.g_sensitivity": "1 deg/h/g",
    "imu.gyro.g_sensitivity_sigma": "0.5 deg/h/g",
    "sweep.key": '"imu.gyro.bias_instability"',
    "sweep.values": '["0.001 deg/h", "0.003 deg/h", "0.01 deg/h"]',
    "sweep.ships_per_value": 100,
}

_DIMENSION_NAMES = {
    "time": "time",
    "angle": "angle",
    "rate": "angular rate",
    "arw": "angle random walk",
    "rrw": "rate random walk",
    "length": "length",
    "speed": "speed",
    "velocity_increment": "velocity increment",
    "accel": "acceleration",
    "vrw": "velocity random walk",
    "accel_rw": "acceleration random walk",
    "ratio": "ratio",
    "small_angle": "small angle",
    "g_sensitivity": "rate per specific force",
    "length_rw": "position random walk",
    "frequency": "frequency",
}


def _default(entry: dict) -> str:
    if entry["key"] == "run.name":
        return "file name"
    if entry.get("required"):
        return "required"
    if entry.get("default_text"):
        return entry["default_text"]
    if entry["kind"] in ("triad", "matrix"):
        return "0"
    if entry["kind"] == "strings":
        return "`[]`"
    default = entry.get("default")
    return (
        "none"
        if default is None
        else f"`{default}`"
        if not isinstance(default, str) or default
        else '`""`'
    )


def _value(entry: dict) -> tuple[str, str]:
    """(dimension or type, example)"""
    kind, given = entry["kind"], EXAMPLES.get(entry["key"])
    if kind in ("quantity", "triad", "matrix"):
        dim = entry["dimension"]
        units_list = ", ".join(f"`{u}`" for u in units.accepted_units(dim))
        described = f"{_DIMENSION_NAMES[dim]} ({units_list})"
        if entry.get("per_second"):
            other = entry["per_second"]
            described += (
                f", or {_DIMENSION_NAMES[other]} per LSB "
                f"({', '.join(f'`{u}`' for u in units.accepted_units(other))}) times T/2"
            )
        q = f'"{given or units.example(dim)}"'
        zero = f'"0 {units.example(dim).split(" ", 1)[1]}"'
        if kind == "triad":
            example = f"{q}, or one per axis: [{q}, {q}, {q}]"
        elif entry.get("short") == "diagonal":
            example = f"{q} (diagonal), or [[{q}, {zero}, {zero}], [{zero}, {q}, {zero}], [{zero}, {zero}, {q}]]"
        elif entry.get("short") == "off-diagonal":
            example = f"{q} (every off-diagonal entry), or a 3x3 array"
        elif kind == "matrix":
            example = f"[[{zero}, {q}, {zero}], [{zero}, {zero}, {zero}], [{zero}, {zero}, {zero}]]"
        else:
            example = q
        return described, example
    if kind == "pair":
        dim = entry["dimension"]
        units_list = ", ".join(f"`{u}`" for u in units.accepted_units(dim))
        q = f'"{units.example(dim)}"'
        return f"pair of {_DIMENSION_NAMES[dim]} ({units_list})", str(given or f"[{q}, {q}]")
    if kind == "strings":
        return "array of strings, each one of " + ", ".join(
            f'`"{c}"`' for c in entry["choices"]
        ), str(given)
    if kind == "string":
        choices = entry.get("choices")
        if choices:
            return "one of " + ", ".join(f'`"{c}"`' for c in choices), f'"{given or choices[-1]}"'
        return "string", f'"{given}"'
    return kind, str(given)


def reference_markdown() -> str:
    lines = [
        "# Scenario reference",
        "",
        "Generated from the scenario parser (`python -m fleetins.engine.scenario_reference`): every key it reads, "
        "with its dimension and accepted units, default and an example. Quantities are strings with a unit "
        '("2 ms", "0.01 deg/h"; `pi` may appear in the number: "pi/7 rad"); a bare number is an error, and '
        "so is an unknown key. `[]` marks an array of tables (`[[motion.segment]]`, or `roll = [ { ... } ]`).",
        "",
    ]
    entries = schema()
    for entry in entries:
        key, kind = entry["key"], entry["kind"]
        if kind in ("table", "array of tables"):
            header = (
                f"[[{key}]]"
                if kind == "array of tables" and "." in key and key.startswith("motion")
                else key
            )
            lines += [
                "",
                f"## `{header}`" if kind == "table" or key.startswith("motion") else f"### `{key}`",
                "",
                DESCRIPTIONS[key][0].upper() + DESCRIPTIONS[key][1:] + ".",
                "",
                "| key | dimension / type | default | example | meaning |",
                "| --- | --- | --- | --- | --- |",
            ]
            continue
        dim, example = _value(entry)
        name = f"`{key.rsplit('.', 1)[-1]}`"
        if entry.get("aliases"):
            name += " (alias " + ", ".join(f"`{a}`" for a in entry["aliases"]) + ")"
        text = DESCRIPTIONS[key].replace("|", "\\|")
        lines.append(f"| {name} | {dim} | {_default(entry)} | `{example}` | {text} |")
    return "\n".join(lines).replace("\n\n\n", "\n\n") + "\n"


if __name__ == "__main__":
    print(reference_markdown(), end="")
