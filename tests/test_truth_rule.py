"""The truth's quadrature rule per scenario (engine/build/motion.py `truth_rule`,
kernels/trajectory.py `collocate5`): where the 5-point rule over the whole update is chosen, its
increments equal those of the 4-point rule per sub-interval to rounding; where its error bound fails
(a 10 ms update, a sea) the 4-point rule is kept, and forcing the 5-point rule there shows the error
the bound guards against.

Both rules run in the generic per-ship kernel, which reads the rule from the Motion struct
(engine/build/motion.py build_motion), so they differ by the rule only. Measured on the seed case
(20 s, CPU), max |difference| over the run per channel, relative to the channel's largest increment:
dtheta 0.9e-15..1.0e-15, dv 1.0e-15..1.2e-15 (a few units in the last place of the node values times
the step: rounding, the rule's own bound there is 1.5e-17)."""

from pathlib import Path

import numpy as np
import pytest

import fleetins.engine.build.motion as parameters
from fleetins.engine.fleet import Fleet
from fleetins.engine.physics.choices import Algorithm, TruthRule
from fleetins.engine.scenario import load_scenario, parse_scenario
from fleetins.kernels.fleet import advance_kernel
from fleetins.kernels.trajectory import GENERIC

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def true_increments(sc, rule, monkeypatch):
    """Recorded true dtheta, dv of ship 0 [sub-interval, 6] after a whole run of the generic
    per-ship kernel with the truth rule forced to `rule`."""
    with monkeypatch.context() as patch:
        patch.setattr(parameters, "truth_rule", lambda _sc: rule)
        fleet = Fleet(
            sc,
            0,
            sc.ships,
            "cpu",
            truth="per-ship",
            chunk_epochs=sc.steps // sc.output_every,
            record_ships=(0,),
        )
        fleet.kernel = advance_kernel(
            False,
            full=fleet.full_sensor_model,
            algorithm=Algorithm.from_label(sc.algorithm),
            motion=GENERIC,
        )
        fleet.start()
        fleet.advance(0, sc.steps)
    return fleet.output.record.numpy()[0, :, 6:12].copy()


def relative_difference(sc, monkeypatch):
    five = true_increments(sc, TruthRule.LOBATTO5, monkeypatch)
    pair = true_increments(sc, TruthRule.LOBATTO4_PAIR, monkeypatch)
    return np.abs(five - pair).max(axis=0) / np.abs(pair).max(axis=0)


def seed(dt_ms="2"):
    text = (SCENARIOS / "seed-paper.toml").read_text().replace('dt = "2 ms"', f'dt = "{dt_ms} ms"')
    return parse_scenario(text, f"seed-paper-{dt_ms}ms.toml", ships=2, duration=20)


def test_seed_takes_the_five_point_rule_and_it_equals_the_pair_rule_to_rounding(monkeypatch):
    sc = seed()
    assert parameters.truth_rule(sc) == TruthRule.LOBATTO5
    assert parameters.motion_kind(sc).rule == TruthRule.LOBATTO5
    rel = relative_difference(sc, monkeypatch)
    assert np.all(rel < 4e-15), rel


def test_slow_updates_keep_the_pair_rule_which_the_five_point_rule_would_miss(monkeypatch):
    """At 10 ms the bound is 6.3e-6 (2.36 * 0.01)^5 = 4.6e-14 and the 4-point rule stays (the
    5-point rule there measured 2.1e-15 relative: the bound, with every frequency summed, is
    conservative); at 25 ms the 5-point rule's error shows well above rounding (measured 1.5e-13
    relative in dtheta)."""
    assert parameters.truth_rule(seed("10")) == TruthRule.LOBATTO4_PAIR
    sc = seed("25")
    assert parameters.truth_rule(sc) == TruthRule.LOBATTO4_PAIR
    rel = relative_difference(sc, monkeypatch)
    assert rel.max() > 1e-14, rel


@pytest.mark.parametrize(
    "name", ["cruise-moderate-sea", "cruise-sea-state-5", "zigzag-manoeuvre", "logged-voyage"]
)
def test_fast_or_uncovered_motions_keep_the_pair_rule(name):
    sc = load_scenario(SCENARIOS / f"{name}.toml", ships=1, duration=4)
    assert parameters.truth_rule(sc) == TruthRule.LOBATTO4_PAIR
