"""User policies for ``benchmark-rl --policy`` that fail in every way (tests of the protocol).

A small module of its own (only ``os`` and ``time``): each benchmark imports it in a child
process, so it should import fast.
"""

from __future__ import annotations

import os
import time


class FirstLegalMove:
    def predict(self, observation):
        return int(observation["action_mask"].argmax())


class Raises(FirstLegalMove):
    def predict(self, observation):
        raise RuntimeError("boom in predict")


class Exits(FirstLegalMove):
    def predict(self, observation):
        raise SystemExit(0)


class Hangs(FirstLegalMove):
    def predict(self, observation):
        time.sleep(600)


class Dies(FirstLegalMove):
    def predict(self, observation):
        os._exit(3)


def raising():
    return Raises()


def exiting():
    return Exits()


def hanging():
    return Hangs()


def dying():
    return Dies()


def flaky():
    """Fails while the file named by UAVTHREAT_TEST_FLAKY does not exist."""
    if not os.path.exists(os.environ["UAVTHREAT_TEST_FLAKY"]):
        raise RuntimeError("not yet")
    return FirstLegalMove()
