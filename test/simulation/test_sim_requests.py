"""Request checks (ValueError naming the field), bounds, the input schedule, progress/cancel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_helpers import dynamics
from armdyn_ros.core import ExternalWrench
from armdyn_ros.core.simulation.simulator import (DEFAULT_INTEGRATOR, INTEGRATORS, EffortSchedule,
                                        SimulationRequest, Simulator)


@pytest.fixture
def sim():
    return Simulator(dynamics("two_link_planar"), max_steps=1_000_000)


def req(**changes) -> SimulationRequest:
    base = dict(positions=[0.1, 0.2], velocities=None, duration=0.1, time_step=1e-3)
    base.update(changes)
    return SimulationRequest(**base)


def test_integrators_and_default():
    assert DEFAULT_INTEGRATOR == "stick_slip"
    assert set(INTEGRATORS) == {"stick_slip", "rk4", "semi_implicit_euler"}


def test_unknown_integrator_lists_the_valid_ones(sim):
    with pytest.raises(ValueError) as err:
        sim.validate(req(integrator="euler"))
    message = str(err.value)
    assert message.startswith("integrator:") and "'euler'" in message
    for name in INTEGRATORS:
        assert name in message


def test_step_counts(sim):
    assert sim.validate(req(duration=1.0, time_step=1e-3)) == 1000
    assert sim.validate(req(duration=0.0015, time_step=1e-3)) == 2  # rounded up
    result = sim.run(req(duration=0.0015))
    assert result.steps == 2 and result.times[-1] == pytest.approx(0.002)


def test_too_many_steps_refused_before_any_work(sim):
    with pytest.raises(ValueError, match=r"^duration: .*1e\+09 steps.*limit of 1000000"):
        sim.validate(req(duration=1e6, time_step=1e-3))
    with pytest.raises(ValueError, match="^duration:"):
        sim.run(req(duration=1e6, time_step=1e-3))
    with pytest.raises(ValueError, match="^duration:"):
        sim.validate(req(duration=1.0, time_step=1e-300))


@pytest.mark.parametrize("field,value", [
    ("duration", 0.0), ("duration", -1.0), ("duration", math.nan), ("duration", math.inf),
    ("duration", "abc"), ("time_step", 0.0), ("time_step", -1e-3), ("time_step", math.nan),
    ("output_rate", -1.0), ("output_rate", math.nan),
])
def test_bad_scalars_named(sim, field, value):
    with pytest.raises(ValueError, match=f"^{field}:"):
        sim.validate(req(**{field: value}))


def test_bad_state_named(sim):
    with pytest.raises(ValueError, match="^positions: expected 2 values"):
        sim.validate(req(positions=[0.0]))
    with pytest.raises(ValueError, match="^velocities: contains NaN"):
        sim.validate(req(velocities=[0.0, math.nan]))
    with pytest.raises(ValueError, match=r"^positions: joint 'joint2' at 3\.5 is outside"):
        sim.validate(req(positions=[0.0, 3.5]))
    sim.validate(req(positions=[0.0, 3.14159 + 1e-10]))  # on the limit within rounding


def test_bad_schedule_named(sim):
    with pytest.raises(ValueError, match=r"^efforts.times: not increasing at index 2"):
        sim.validate(req(efforts=EffortSchedule([0.0, 0.2, 0.1], np.zeros((3, 2)))))
    with pytest.raises(ValueError, match=r"^efforts.times: not increasing at index 1"):
        sim.validate(req(efforts=EffortSchedule([0.0, 0.0], np.zeros((2, 2)))))
    with pytest.raises(ValueError, match=r"^efforts.efforts: expected shape \(2, 2\)"):
        sim.validate(req(efforts=EffortSchedule([0.0, 0.1], np.zeros((2, 3)))))
    with pytest.raises(ValueError, match=r"^efforts.efforts: NaN or Inf at index 1"):
        sim.validate(req(efforts=EffortSchedule([0.0, 0.1], [[0.0, 0.0], [0.0, math.inf]])))
    with pytest.raises(ValueError, match=r"^efforts.times: NaN or Inf at index 0"):
        sim.validate(req(efforts=EffortSchedule([math.nan], [[0.0, 0.0]])))


def test_bad_wrench_named(sim):
    with pytest.raises(ValueError, match=r"external_wrenches\[0\]"):
        sim.validate(req(wrenches=[ExternalWrench("nowhere", (0, 0, 0, 0, 0, 0))]))


def test_sample_limit():
    sim = Simulator(dynamics("two_link_planar"), max_samples=50)
    with pytest.raises(ValueError, match="^output_rate: 101 output samples"):
        sim.validate(req(duration=0.1))
    assert sim.validate(req(duration=0.1, output_rate=100.0)) == 100  # 11 samples


def test_schedule_zero_order_hold():
    sched = EffortSchedule(np.array([0.1, 0.3]), np.array([[1.0, 2.0], [3.0, 4.0]])).checked(2)
    np.testing.assert_array_equal(sched.at(0.0), [0.0, 0.0])   # zero before the first time
    np.testing.assert_array_equal(sched.at(0.1), [1.0, 2.0])   # applies from its time
    np.testing.assert_array_equal(sched.at(0.299), [1.0, 2.0])
    np.testing.assert_array_equal(sched.at(5.0), [3.0, 4.0])   # the last one holds
    # on the step grid: a time 1e-12 s after a step start counts as at that start
    np.testing.assert_array_equal(sched.step_index(1e-3, np.array([99, 100, 299, 300])),
                                  [-1, 0, 0, 1])


def test_schedule_applied_on_the_step_grid(sim):
    """Motor effort per sample = the schedule at the step start (0.1 s = step 100); of two
    entries within the same step the later wins."""
    sched = EffortSchedule([0.0, 0.1, 0.1000000000001, 0.15], [[1.0, 0.0], [2.0, 0.0],
                                                              [3.0, 0.0], [4.0, 0.0]])
    result = sim.run(req(duration=0.2, efforts=sched, integrator="rk4"))
    k = np.round(result.times / 1e-3).astype(int)
    expected = np.select([k < 100, k < 150], [1.0, 3.0], 4.0)
    np.testing.assert_array_equal(result.motor_efforts[:, 0], expected)
    np.testing.assert_array_equal(result.efforts[:, 0], expected)  # rk4, no friction


def test_progress_every_five_percent_and_every_sample(sim):
    calls = []
    sim.run(req(duration=1.0, output_rate=10.0), lambda f, t: calls.append((f, t)) or True)
    fractions = np.array([f for f, _ in calls])
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert np.diff(fractions).max() <= 0.05 + 1e-12
    times = np.array([t for _, t in calls])
    for sample in np.arange(0.0, 1.0 + 1e-9, 0.1):
        assert np.min(np.abs(times - sample)) < 1e-9
    every = []
    sim.run(req(duration=0.05), lambda f, t: every.append(t) or True)
    assert len(every) == 51  # output every step: checked every step


def test_cancel_returns_the_samples_so_far(sim):
    seen = []

    def stop_at_half(fraction, sim_time):
        seen.append(sim_time)
        return fraction < 0.5

    result = sim.run(req(duration=1.0, output_rate=100.0), stop_at_half)
    assert result.cancelled
    assert result.times[-1] == pytest.approx(0.5)
    assert result.times.size == 51 and result.positions.shape == (51, 2)
    assert result.steps == 501
    full = sim.run(req(duration=1.0, output_rate=100.0))
    assert not full.cancelled and full.steps == 1000
    np.testing.assert_array_equal(result.positions, full.positions[:51])
