"""Fig. 5's dive timing: moving a falling hopper's dive to the limit, scored by the
time-limited return (equation 2)."""

from __future__ import annotations

import numpy as np
import pytest

from tl_core.analysis.dive_timing import (
    DIVE_STEPS,
    STEADY_FROM,
    dive_at_the_limit,
    dive_gains,
    time_limited_return,
)
from tl_core.checkpoints import load_checkpoint
from tl_core.shipped import STATIC_DIR


def test_the_time_limited_return_weighs_step_t_by_gamma_to_the_t():
    assert time_limited_return([1.0, 2.0, 4.0], 0.5) == 1.0 + 1.0 + 1.0
    assert time_limited_return([3.0] * 7, 1.0) == 21.0


def test_the_dive_moves_to_the_limit_and_the_hopping_before_it_goes_on():
    hopping, dive = [2.0] * 200, [9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0, 0.5]
    rewards = np.array([0.0] * STEADY_FROM + hopping + dive)
    moved = dive_at_the_limit(rewards, 300)
    assert len(moved) == 300
    assert (moved[-DIVE_STEPS:] == dive).all()
    assert (moved[len(rewards) - DIVE_STEPS : 300 - DIVE_STEPS] == 2.0).all()
    # undiscounted, the gain is the extra hopping; discounted, the dive is also worth less late
    extra = (300 - len(rewards)) * 2.0
    assert time_limited_return(moved, 1.0) - time_limited_return(rewards, 1.0) == extra
    late = time_limited_return(moved, 0.99) - time_limited_return(rewards, 0.99)
    assert 0 < late < extra * 0.99 ** (len(rewards) - DIVE_STEPS)


def test_an_episode_that_reaches_the_limit_has_no_dive_to_move():
    with pytest.raises(ValueError, match="no early dive"):
        dive_at_the_limit(np.ones(300), 300)


def test_the_shipped_time_aware_hopper_would_gain_more_undiscounted_than_discounted():
    checkpoint = load_checkpoint(
        STATIC_DIR / "campaign/fig5-photo-finish/policies/gamma0.99/ta-seed2000.pt"
    )
    gains = dive_gains(checkpoint["policy"], checkpoint["config"], 3, 12345)
    assert gains  # this seed falls before T
    for gain in gains:
        assert gain["end_step"] < 300
        assert 0 < gain["gain"] < gain["undiscounted_gain"]


def test_a_hopper_that_falls_on_its_last_step_has_dived_at_the_limit():
    """Fig. 5 at γ=1: a TA hopper falls at step T itself (terminated, 300 steps); only the
    episodes that fall earlier have a dive to move."""
    import json

    result = json.loads((STATIC_DIR / "campaign/fig5-photo-finish/gamma1.json").read_text())
    entry = next(
        run
        for run in result["runs"]
        if run["agent"] == "ta"
        and any(e["end_step"] == 300 and e["ended"] == "terminated"
                for e in run["evaluation"]["episodes"])
    )  # fmt: skip
    checkpoint = load_checkpoint(STATIC_DIR / "campaign" / entry["policy"])
    gains = dive_gains(checkpoint["policy"], checkpoint["config"], 10, 12345)
    falls = [e for e in entry["evaluation"]["episodes"] if e["end_step"] < 300]
    assert len(gains) == len([e for e in falls if e["ended"] == "terminated"])
    assert all(gain["end_step"] < 300 for gain in gains)
