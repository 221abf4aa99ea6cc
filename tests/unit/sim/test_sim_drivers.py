"""The driver contract (tests/contracts/drivers.py) on the simulated drivers over the world."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest
from contracts.drivers import CHECKS, Harness, contract_world_params


def _sim_harness() -> Harness:
    from auslun_core.sim.drivers import sim_driver_set
    from auslun_core.sim.scenario import load_scenario
    from auslun_core.sim.world import World

    rng = np.random.default_rng(42)
    world = World(load_scenario("yas", rng), contract_world_params(), rng)
    return Harness(sim_driver_set(world), lambda: world.advance(0.1), lambda: None, world=world)



@pytest.fixture
def harness() -> Iterator[Harness]:
    h = _sim_harness()
    try:
        yield h
    finally:
        h.close()


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
def test_sim_drivers_keep_the_contract(check: Callable[[Harness], None], harness: Harness) -> None:
    check(harness)


class _Unquantized:
    """A datalink that reports the exact range (a driver that forgot the 10 m quantization)."""

    def __init__(self, inner: object, world: object) -> None:
        self._inner, self._world = inner, world

    def __getattr__(self, name: str) -> object:
        return getattr(self._inner, name)

    def range_to_usv(self) -> tuple[float, float] | None:
        r = self._inner.range_to_usv()  # type: ignore[attr-defined]
        return None if r is None else (r[0], r[1] + 3.7)


class _Repeating:
    """A datalink that returns the same arrival twice."""

    def __init__(self, inner: object) -> None:
        self._inner, self._last = inner, None

    def __getattr__(self, name: str) -> object:
        return getattr(self._inner, name)

    def range_to_usv(self) -> tuple[float, float] | None:
        r = self._inner.range_to_usv()  # type: ignore[attr-defined]
        if r is not None:
            self._last = r
            return r
        return self._last


def test_the_contract_catches_drivers_that_break_it(harness: Harness) -> None:
    from contracts.drivers import check_datalink_ranges_are_quantized, check_ranges_are_returned_once_per_arrival

    good = harness.drivers.datalink
    harness.drivers.datalink = _Unquantized(good, harness.world)  # type: ignore[assignment]
    with pytest.raises(AssertionError):
        check_datalink_ranges_are_quantized(harness)
    harness.drivers.datalink = _Repeating(good)  # type: ignore[assignment]
    with pytest.raises(AssertionError):
        check_ranges_are_returned_once_per_arrival(harness)
