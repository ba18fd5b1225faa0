"""The hand-written update of ``benchmarks/update_floor.py`` computes the gradients autograd computes."""

import sys
from pathlib import Path

import torch as th

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import update_floor  # noqa: E402


def test_manual_update_equals_the_autograd_update():
    manual, autograd = update_floor.HandWrittenUpdate(seed=3), update_floor.HandWrittenUpdate(seed=3)
    for expected, actual in zip(autograd.parameters(), manual.parameters(), strict=True):
        assert th.equal(expected, actual)  # the same starting weights
    for _ in range(3):
        th.manual_seed(11)
        losses = autograd.autograd_step()
        th.manual_seed(11)
        manual_losses = manual.manual_step()
        for expected, actual in zip(losses, manual_losses, strict=True):
            th.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-6)
        # the gradients themselves (Adam's steps alone would hide a wrong scale)
        expected_params = autograd.actor_params + autograd.critic_params
        for expected, actual in zip(expected_params, manual.actor_params + manual.critic_params, strict=True):
            th.testing.assert_close(actual.grad, expected.grad, rtol=1e-4, atol=1e-7)
    # weights, targets and (through them) every gradient and Adam moment agree after three updates
    for expected, actual in zip(autograd.parameters(), manual.parameters(), strict=True):
        th.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-6)
