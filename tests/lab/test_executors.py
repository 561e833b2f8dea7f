"""The local executor's worker processes: told to stop, they stop."""

import os
import signal

import pytest

from fleet.lab.executors import ATTEMPTS, LocalExecutor
from fleet.wire.errors import RunError


def _terminated_mid_run(payload: dict) -> dict:
    os.kill(os.getpid(), signal.SIGTERM)  # what the pool's terminate() sends a worker
    return payload


@pytest.mark.timeout(60)
def test_a_worker_told_to_stop_dies_even_under_a_command_that_turns_sigterm_into_an_interrupt():
    # the command (fleet experiment, fleet sweep) turns SIGTERM into KeyboardInterrupt; its forked
    # workers must not: a worker's SIGTERM ends it (here the pool counts dead workers, retries and
    # gives up), where the inherited handler made the job return an interrupt and the worker
    # wait for the next
    def interrupt(*_):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        ex = LocalExecutor(1)
        try:
            with pytest.raises(RunError, match=f"worker processes died {ATTEMPTS} times"):
                ex.run(_terminated_mid_run, {"a": {"x": 1}}, lambda k, r: None)
        except KeyboardInterrupt:
            pytest.fail("the worker took its SIGTERM as an interrupt and lived on")
        assert ex.retried == ATTEMPTS - 1
    finally:
        signal.signal(signal.SIGTERM, old)
