"""Per-ship truth kernels compiled per kind of motion (kernels/trajectory.py MotionKind,
engine/build/motion.py motion_kind): the same bits as the generic kernel, which reads the same
choices from the Motion struct at run time; and the truth profile, which steps whole updates, gives
the same samples whatever its block boundaries."""

from pathlib import Path

import numpy as np
import pytest

from fleetins.engine.fleet import Fleet, truth_blocks
from fleetins.engine.physics.choices import Algorithm
from fleetins.engine.scenario import load_scenario
from fleetins.kernels.fleet import advance_kernel
from fleetins.kernels.trajectory import GENERIC

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def advanced(sc, kernel=None):
    """Epoch buffer and recorded increments of ship 0 after a whole run of per-ship truth in one
    launch."""
    fleet = Fleet(
        sc,
        0,
        sc.ships,
        "cpu",
        truth="per-ship",
        chunk_epochs=sc.steps // sc.output_every,
        record_ships=(0,),
    )
    if kernel is not None:
        fleet.kernel = kernel
    fleet.start()
    fleet.advance(0, sc.steps)
    return fleet.output.epochs.numpy().copy(), fleet.output.record.numpy().copy(), fleet


@pytest.mark.parametrize(
    "name",
    [
        "seed-paper",
        "seed-paper-eq4-literal",
        "zigzag-manoeuvre",
        "logged-voyage",
        "cruise-sea-state-5",
    ],
)
def test_kind_kernel_equals_the_generic_kernel_bit_for_bit(name):
    sc = load_scenario(SCENARIOS / f"{name}.toml", ships=2, duration=4)
    epochs, record, fleet = advanced(sc)
    kind = fleet.motion_kind
    assert None not in kind and fleet.kernel.key.endswith(kind.tag), (kind, fleet.kernel.key)
    generic = advance_kernel(
        False,
        full=fleet.full_sensor_model,
        algorithm=Algorithm.from_label(sc.algorithm),
        motion=GENERIC,
    )
    assert generic is not fleet.kernel
    epochs_g, record_g, _ = advanced(sc, generic)
    assert np.array_equal(epochs, epochs_g) and np.array_equal(record, record_g)


@pytest.mark.parametrize("every, block", [(1, 3), (3, 5)])
def test_truth_profile_is_the_same_whatever_the_blocks(every, block):
    """Blocks of odd length and odd sample spacings start mid-update; the profile kernel steps whole
    updates and writes the samples after sub-interval 1 from the update's mid state."""
    sc = load_scenario(SCENARIOS / "zigzag-manoeuvre.toml", ships=1, duration=1)
    whole = next(truth_blocks(sc, every=every, block=10**6))
    parts = list(truth_blocks(sc, every=every, block=block))
    assert len(parts) > 2
    for key, value in whole.items():
        assert np.array_equal(np.concatenate([p[key] for p in parts]), value), key
