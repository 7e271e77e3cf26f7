"""Grade presets: class values of a whole gyro and accelerometer triad, written as scenario keys
with units.

`grade = "navigation"` in ``[imu]`` (both triads) or in ``[imu.gyro]`` / ``[imu.accel]`` (that
triad; it wins over the ``[imu]`` one) fills every term the table does not set itself: any key
written in the table overrides the preset's value of that term (and its aliases count as the key).
The presets hold only per-ship random parts (``*_sigma``) and stochastic terms, no fixed parts: a
preset fleet is a Monte Carlo over the class.

Every value below names its source. "assumed" marks a value that no cited datasheet or table gives
(a correlation time, a VRW missing from a brochure, a misalignment of a calibrated triad): it is a
choice, kept within the class, and any scenario can override it. ``bias_instability`` is the
stationary 1-sigma of the first-order Gauss-Markov bias (its Allan deviation peaks at 0.617 of it,
at 1.89 correlation times), so a datasheet "bias instability" B (the Allan floor) corresponds to
sigma = B / 0.617; the presets take the datasheet figure itself as sigma, i.e. they are conservative
by that factor.

Sources
  [ES20] N. El-Sheimy, A. Youssef, "Inertial sensors technologies for navigation applications: state
         of the art and future trends", Satellite Navigation 1:2 (2020), Table 1 (IMU grades:
         strategic, navigation, tactical, commercial; gyro drift, gyro random walk, accelerometer
         bias).
  [G13]  P. D. Groves, "Principles of GNSS, Inertial, and Multisensor Integrated Navigation
         Systems", 2nd ed., Artech House 2013, ch. 4.4 (error characteristics of the IMU grades:
         marine, aviation, intermediate, tactical, consumer); cited for the classes only, no value
         below is taken from it.
  [HG9900] Honeywell HG9900 IMU brochure N61-1638-000-000 (navigation-grade RLG): gyro bias 0.0035
         deg/h, ARW 0.002 deg/sqrt(h), gyro scale factor 5 ppm, accelerometer bias 25 ug, scale
         factor 100 ppm (1 sigma); no VRW listed.
  [STIM300] Safran Sensonor STIM300 datasheet (tactical-grade MEMS IMU, 10 g accelerometers): gyro
         bias instability 0.5 deg/h, ARW 0.15 deg/sqrt(h), scale factor 500 ppm, misalignment 1
         mrad, g-sensitivity 1 deg/h/g (g-compensated); accelerometer bias instability 0.05 mg, VRW
         0.06 m/s/sqrt(h), on/off bias 0.75 mg, scale factor 300 ppm, misalignment 1 mrad.
  [HG1700] Honeywell HG1700 IMU brochure N61-1619-000-001 (tactical RLG): gyro bias 1 deg/h, ARW
         0.125 deg/sqrt(h), accelerometer bias 1 mg.
  [MTi1] Xsens MTi-1 datasheet (industrial MEMS module): gyro in-run bias stability 10 deg/h, noise
         density 0.007 deg/s/sqrt(Hz); accelerometer in-run bias stability 0.03 mg, noise density
         120 ug/sqrt(Hz).
(The HG9900, HG1700 and STIM300 figures as tabulated with their datasheet links in NavToolkit's
`hg9900_model`, `hg1700_model` and `stim300_model`; the MTi-1 figures as tabulated in Transactions
on Aerospace Research, doi:10.2478/tar-2023-0022.)"""

from __future__ import annotations

GRADES = ("strategic", "navigation", "tactical", "industrial")

PRESETS: dict[str, dict[str, dict[str, str]]] = {
    # Strategic (submarine / ICBM class) [ES20]: gyro drift 0.0001-0.001 deg/h, accelerometer bias
    # 0.1-1 ug.
    "strategic": {
        "gyro": {
            "bias_sigma": "0.0005 deg/h",  # [ES20] mid of 0.0001-0.001 deg/h
            "bias_instability": "0.0002 deg/h",  # within [ES20]'s drift class; value assumed
            "bias_correlation_time": "3600 s",  # assumed
            # assumed, below [ES20]'s navigation-grade 0.002 deg/sqrt(h)
            "noise": "0.0005 deg/sqrt(h)",
            "scale_factor_sigma": "1 ppm",  # assumed
            "misalignment_sigma": "1 arcsec",  # assumed (calibrated triad)
        },
        "accel": {
            "bias_sigma": "1 ug",  # [ES20] upper end of 0.1-1 ug
            "bias_instability": "0.5 ug",  # assumed, within [ES20]'s class
            "bias_correlation_time": "3600 s",  # assumed
            "noise": "1 ug/sqrt(Hz)",  # assumed
            "scale_factor_sigma": "10 ppm",  # assumed
            "misalignment_sigma": "1 arcsec",  # assumed
        },
    },
    # Navigation grade (RLG / FOG, ~1 nmi/h) [ES20] (gyro drift < 0.01 deg/h, ARW < 0.002
    # deg/sqrt(h), accelerometer bias < 100 ug), [G13] aviation/marine classes; values of the HG9900
    # [HG9900].
    "navigation": {
        "gyro": {
            "bias_sigma": "0.0035 deg/h",  # [HG9900]
            "bias_instability": "0.001 deg/h",  # assumed, below the turn-on bias
            "bias_correlation_time": "3600 s",  # assumed
            "noise": "0.002 deg/sqrt(h)",  # [HG9900] ARW
            "scale_factor_sigma": "5 ppm",  # [HG9900]
            "misalignment_sigma": "5 arcsec",  # assumed (calibrated RLG triad)
        },
        "accel": {
            "bias_sigma": "25 ug",  # [HG9900]
            "bias_instability": "10 ug",  # assumed, below the turn-on bias
            "bias_correlation_time": "3600 s",  # assumed
            # assumed (no VRW in [HG9900]); as scenarios/cruise-moderate-sea
            "noise": "10 ug/sqrt(Hz)",
            "scale_factor_sigma": "100 ppm",  # [HG9900]
            "misalignment_sigma": "5 arcsec",  # assumed
        },
    },
    # Tactical grade (1-10 deg/h, 1-5 mg [ES20]; [G13] tactical class): a tactical MEMS IMU, the
    # STIM300.
    "tactical": {
        "gyro": {
            "bias_sigma": "1 deg/h",  # [HG1700], lower end of [ES20]'s 1-10 deg/h
            "bias_instability": "0.5 deg/h",  # [STIM300]
            "bias_correlation_time": "600 s",  # assumed
            "noise": "0.15 deg/sqrt(h)",  # [STIM300]
            "scale_factor_sigma": "500 ppm",  # [STIM300]
            "misalignment_sigma": "1 mrad",  # [STIM300]
            "g_sensitivity_sigma": "1 deg/h/g",  # [STIM300] (g-compensated), on the diagonal
        },
        "accel": {
            "bias_sigma": "0.75 mg",  # [STIM300] on/off repeatability (10 g range)
            "bias_instability": "0.05 mg",  # [STIM300]
            "bias_correlation_time": "600 s",  # assumed
            "noise": "0.06 m/s/sqrt(h)",  # [STIM300]
            "scale_factor_sigma": "300 ppm",  # [STIM300]
            "misalignment_sigma": "1 mrad",  # [STIM300]
        },
    },
    # Industrial / commercial MEMS ([ES20] commercial: gyro drift 0.1 deg/s, accelerometer bias
    # 100-1000 ug; [G13] consumer/automotive class): the MTi-1 class [MTi1].
    "industrial": {
        "gyro": {
            "bias_sigma": "0.1 deg/s",  # [ES20] commercial
            "bias_instability": "10 deg/h",  # [MTi1] in-run bias stability
            "bias_correlation_time": "100 s",  # assumed
            "noise": "0.007 deg/s/sqrt(Hz)",  # [MTi1] (0.42 deg/sqrt(h))
            "scale_factor_sigma": "0.1 %",  # assumed
            "misalignment_sigma": "0.1 deg",  # assumed
            "g_sensitivity_sigma": "0.01 deg/s/g",  # assumed (typical of uncompensated MEMS gyros)
        },
        "accel": {
            "bias_sigma": "1 mg",  # [ES20] commercial, upper end
            "bias_instability": "0.03 mg",  # [MTi1] in-run bias stability
            "bias_correlation_time": "100 s",  # assumed
            "noise": "120 ug/sqrt(Hz)",  # [MTi1]
            "scale_factor_sigma": "0.1 %",  # assumed
            "misalignment_sigma": "0.1 deg",  # assumed
        },
    },
}
