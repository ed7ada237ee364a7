"""The lesson "Pitfalls in your own loop": its snippets are the code of
examples/autoreset_pitfalls.py, and each converges on the last-state probe to the value the
lesson says, computed exactly (`tl_core.claims`)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from gymnasium.vector import AutoresetMode

from examples import autoreset_pitfalls as pitfalls
from tl_core import claims

ROOT = Path(__file__).resolve().parents[1]
LESSON = ROOT / "lessons" / "12-pitfalls-in-your-own-loop.md"


def value(name: str) -> float:
    return claims.CLAIMS[name].compute()


def learn(mode, update):
    """The example's learner, at the lesson's limit and discount."""
    return pitfalls.learn(mode, update, time_limit=claims.PITFALL_LIMIT, gamma=claims.PITFALL_GAMMA)


def test_every_snippet_of_the_lesson_is_the_examples_code():
    source = (ROOT / "examples" / "autoreset_pitfalls.py").read_text()
    snippets = re.findall(r"```python\n(.*?)```", LESSON.read_text(), flags=re.S)
    assert len(snippets) == 3
    for snippet in snippets:
        assert snippet in source, snippet


@pytest.mark.parametrize(
    "mode,update,claim_a,claim_b",
    [
        (AutoresetMode.NEXT_STEP, pitfalls.next_step_update, "pitfall_bootstrap_value_a",
         "pitfall_bootstrap_value_b"),
        (AutoresetMode.SAME_STEP, pitfalls.same_step_update, "pitfall_bootstrap_value_a",
         "pitfall_bootstrap_value_b"),
        (AutoresetMode.SAME_STEP, pitfalls.done_means_end_update, None, "pitfall_stop_value_b"),
        (AutoresetMode.SAME_STEP, pitfalls.reset_obs_update, None, "pitfall_reset_value_b"),
    ],
)  # fmt: skip
def test_each_line_converges_to_the_value_the_lesson_gives(mode, update, claim_a, claim_b):
    v_a, v_b = learn(mode, update)
    assert v_b == pytest.approx(value(claim_b), abs=0.05)
    if claim_a is not None:
        assert v_a == pytest.approx(value(claim_a), abs=0.05)


def test_under_next_step_learning_the_reset_step_is_a_mistake_of_its_own():
    right = value("pitfall_bootstrap_value_b")
    _, unmasked = learn(AutoresetMode.NEXT_STEP, pitfalls.unmasked_reset_update)
    assert unmasked > right + 0.5  # the made-up move from B to A, worth more
    _, both = learn(AutoresetMode.NEXT_STEP, pitfalls.done_means_end_update)
    assert abs(both - right) > 0.1 and abs(both - value("pitfall_stop_value_b")) > 0.1
