"""The closed choices of a scenario as IntEnums, declared once: scenario validation reads their
labels, the kernels compare against the members (Warp folds IntEnum members to integer constants),
replay uses both."""

from __future__ import annotations

from enum import IntEnum


class Choice(IntEnum):
    """An IntEnum whose members are written in scenarios as lower-case labels with dashes
    ("two-sample")."""

    @property
    def label(self) -> str:
        return self.name.lower().replace("_", "-")

    @classmethod
    def labels(cls) -> tuple[str, ...]:
        return tuple(m.label for m in cls)

    @classmethod
    def aliases(cls) -> dict[str, str]:
        """Former names still accepted: alias -> label."""
        return {}

    @classmethod
    def accepted(cls) -> tuple[str, ...]:
        """Every name a scenario may write: the labels, then the aliases."""
        return cls.labels() + tuple(cls.aliases())

    @classmethod
    def from_label(cls, label: str) -> "Choice":
        label = cls.aliases().get(label, label)
        for m in cls:
            if m.label == label:
                return m
        raise ValueError(f"{label!r} is not one of {', '.join(cls.accepted())}")


class Algorithm(Choice):
    """Strapdown update (kernels/strapdown.py)."""

    TWO_SAMPLE = 0  # the seed's two-sample coning and sculling
    HIGH_ORDER = (
        1  # fourth order: previous-sample coning/sculling and Simpson-class navigation-frame terms
    )

    @classmethod
    def aliases(cls) -> dict[str, str]:
        return {
            "three-sample": "high-order"
        }  # the option's name before its navigation-frame terms were raised


class VerticalChannel(Choice):
    """How the mechanization's height and vertical velocity are kept."""

    TRUTH = 0  # replaced by the truth at every update (an external height reference)
    FREE = 1  # pure inertial (unstable)
    HOLD = 2  # held at the initial height, v_D = 0


class VelocityModel(Choice):
    """Ground velocity of the trajectory (kernels/trajectory.py)."""

    BODY = 0  # seed eq. 4: V^n = C_b^n V^b, the track swings with the attitude
    COURSE = 1  # along the course over ground in the level track frame


class TruthRule(Choice):
    """Quadrature of the per-ship truth over one strapdown update (kernels/trajectory.py
    `truth_update`), chosen from the scenario by engine/build/motion.py `truth_rule`."""

    LOBATTO4_PAIR = (
        0  # 4-point Lobatto IIIA per sub-interval: six new nodes per update (any motion)
    )
    # 5-point Lobatto IIIA over the update, its midpoint on the sub-interval boundary: four new
    LOBATTO5 = 1
    # nodes; exact to rounding only for slow enough motion


class MeanMotion(Choice):
    """How the mean motion (speed and course, or the track) is evaluated (kernels/trajectory.py
    `mean_at`)."""

    STEP = 0  # segments of constant acceleration and turn rate (jumps at the boundaries)
    SMOOTH = 1  # segments joined by C2 transitions: speed and course polynomials in time per piece
    # a C2 cubic spline of latitude, longitude and heading in time (imported or waypoint track)
    TRACK = 2


class AidingKind(Choice):
    """An aiding source ([[aiding]] kind; kernels/aiding.py has one struct per source)."""

    GNSS = 0  # position and / or velocity fixes
    LOG = 1  # the velocity over ground along the forward axis (EM log)
    DVL = 2  # the velocity over ground in three body axes (Doppler velocity log)
    DEPTH = 3  # the depth of the IMU point
    HEADING = 4  # a heading reference (gyrocompass)
