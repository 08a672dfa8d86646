"""Standing evaluation timing: a static flag is the state after its step, at (t + 1) dt."""

from __future__ import annotations

import pytest
import torch

from cassie_dash.analysis.stand_eval import StandCriteria, held_within


def _trace() -> torch.Tensor:
    """8 steps, 3 worlds: static from index 0, 3 and 4 on."""
    static = torch.zeros(8, 3, dtype=torch.bool)
    static[0:, 0] = True
    static[3:, 1] = True
    static[4:, 2] = True
    return static


def test_a_stand_reached_after_the_reach_steps_does_not_count() -> None:
    """Reach within 4 steps: static[3] is the state after the 4th step (in time), static[4]
    after the 5th (too late)."""
    held, first = held_within(_trace(), reach_steps=4, hold_steps=2)
    assert held.tolist() == [True, True, False]
    assert first.tolist() == [0, 3, -1]


def test_reach_time_is_the_time_of_the_state_after_the_step() -> None:
    """dt 0.5 s, reach within 2 s, hold 1 s: world 0 is static at 0.5 s (after step 0), world 1
    at 2.0 s (just in time), world 2 at 2.5 s (too late)."""
    from cassie_dash.analysis.stand_eval import stand_reached

    held, at = stand_reached(_trace(), 0.5, StandCriteria(reach_s=2.0, hold_s=1.0))
    assert held.tolist() == [True, True, False]
    assert at.tolist() == [0.5, 2.0, float("inf")]
    ones = torch.ones(5, 2, dtype=torch.bool)
    held, at = stand_reached(ones, 0.5, StandCriteria(reach_s=5.0, hold_s=0.0))
    assert held.all() and at.tolist() == [0.5, 0.5]  # the first recorded state


def test_nothing_is_reached_within_no_steps_and_a_short_trace_is_refused() -> None:
    static = torch.ones(5, 2, dtype=torch.bool)
    held, first = held_within(static, reach_steps=0, hold_steps=2)
    assert held.tolist() == [False, False] and first.tolist() == [-1, -1]
    with pytest.raises(ValueError, match="5 steps are fewer than the hold window of 6"):
        held_within(static, reach_steps=2, hold_steps=6)
