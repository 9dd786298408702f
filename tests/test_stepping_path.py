"""The way of stepping (tdem.run.stepping_path): forced, or chosen by timing both ways on the run's
own steps. A fake clock and made-up timings: the choice is the faster way, a trial comes again
when the particle count has changed by the size class or after its time, and small scenes take
one thread without a trial."""
import pytest

import tdem.run.stepping_path as stepping_path
from tdem.run.stepping_path import (ALL_THREADS, ONE_THREAD, RETRIAL_FACTOR, RETRIAL_SECONDS, RUNNING_SECONDS,
                                 SHARED_CHECK_SECONDS, SHARED_CPU_FRACTION, SIZE_CLASS_FACTOR, TRIAL_PARTICLE_STEPS_PER_LAUNCH,
                                 TRIAL_ROUNDS, TRIAL_SECONDS, SteppingPath)


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


@pytest.fixture(autouse=True)
def the_shipped_floor(monkeypatch):
    """The suite's workers step on one thread (tests/conftest.py); these tests use the shipped
    floor of the choice."""
    monkeypatch.setattr(stepping_path, "MIN_PARTICLES_FOR_THREADS", 256)


STRETCH_SECONDS = 0.05  # one launch and its rebuild


def step(choice, way, ns_per_particle_step, clock, cpu_share=1.0):
    clock.now += STRETCH_SECONDS
    choice.record(way, int(STRETCH_SECONDS / (ns_per_particle_step * 1e-9)), STRETCH_SECONDS, cpu_share)


def trial(choice, n, ns_per_particle_step, clock, cpu_share=1.0):
    """Step ``n`` particles the way ``choice`` says until its trial ends, each way at its cost
    (the all-threads launches getting ``cpu_share`` of their lanes' CPUs); the ways of the
    stretches."""
    ways = []
    while True:
        way = choice.next(n)
        if choice.trial is None:
            return ways
        ways.append(way)
        step(choice, way, ns_per_particle_step[way], clock, cpu_share if way == ALL_THREADS else 1.0)


def test_the_faster_way_is_kept_after_timing_both():
    clock = Clock()
    choice = SteppingPath(forced=None, clock=clock)
    ways = trial(choice, 5000, {ONE_THREAD: 120.0, ALL_THREADS: 75.0}, clock)
    # in turn, round after round, each way as long as a round asks
    per_round = round(TRIAL_SECONDS / STRETCH_SECONDS)
    assert ways == ([ONE_THREAD] * per_round + [ALL_THREADS] * per_round) * TRIAL_ROUNDS
    assert choice.chosen == ALL_THREADS and choice.next(5000) == ALL_THREADS
    record = choice.history[-1]
    assert record["ns_per_particle_step_one_thread"] == pytest.approx(120.0, rel=1e-5, abs=0)
    assert record["ns_per_particle_step_all_threads"] == pytest.approx(75.0, rel=1e-5, abs=0)


def test_one_thread_is_kept_where_the_second_does_not_pay():
    clock = Clock()
    choice = SteppingPath(forced=None, clock=clock)
    trial(choice, 1000, {ONE_THREAD: 100.0, ALL_THREADS: 140.0}, clock)
    assert choice.chosen == ONE_THREAD and choice.next(1000) == ONE_THREAD


def test_a_new_size_class_or_the_time_brings_a_new_trial():
    clock = Clock()
    choice = SteppingPath(forced=None, clock=clock)
    trial(choice, 1000, {ONE_THREAD: 100.0, ALL_THREADS: 140.0}, clock)
    choice.next(int(1000 * SIZE_CLASS_FACTOR) - 1)
    assert choice.trial is None  # within the size class: no trial
    trial(choice, int(1000 * SIZE_CLASS_FACTOR), {ONE_THREAD: 120.0, ALL_THREADS: 80.0}, clock)
    assert choice.chosen == ALL_THREADS and len(choice.history) == 2
    clock.now += RETRIAL_SECONDS  # the machine's load may have changed: time both again
    trial(choice, int(1000 * SIZE_CLASS_FACTOR), {ONE_THREAD: 120.0, ALL_THREADS: 300.0}, clock)
    assert choice.chosen == ONE_THREAD and len(choice.history) == 3


def test_the_chosen_way_grown_slower_than_the_other_was_brings_a_trial_at_once():
    """Another run starts on the machine: the two threads' way slows down beyond what one thread
    cost in the last trial, and a trial comes within RUNNING_SECONDS, long before RETRIAL_SECONDS."""
    clock = Clock()
    choice = SteppingPath(forced=None, clock=clock)
    trial(choice, 5000, {ONE_THREAD: 120.0, ALL_THREADS: 75.0}, clock)
    start = clock.now
    for _ in range(int(10 * RUNNING_SECONDS / STRETCH_SECONDS)):  # as fast as in the trial: no trial
        assert choice.next(5000) == ALL_THREADS and choice.trial is None
        step(choice, ALL_THREADS, 75.0, clock)
    slowed = 1.05 * RETRIAL_FACTOR * 120.0
    while choice.next(5000) == ALL_THREADS and choice.trial is None:
        step(choice, ALL_THREADS, slowed, clock)
    assert choice.trial is not None and clock.now - start < RETRIAL_SECONDS
    trial(choice, 5000, {ONE_THREAD: 120.0, ALL_THREADS: slowed}, clock)
    assert choice.chosen == ONE_THREAD


def test_forced_ways_and_small_scenes_take_no_trial():
    assert SteppingPath(forced=ALL_THREADS).next(10) == ALL_THREADS
    assert SteppingPath(forced=ONE_THREAD).next(10 ** 6) == ONE_THREAD
    choice = SteppingPath(forced=None)
    assert choice.next(stepping_path.MIN_PARTICLES_FOR_THREADS - 1) == ONE_THREAD and choice.trial is None
    assert not choice.may_use(ALL_THREADS, stepping_path.MIN_PARTICLES_FOR_THREADS - 1)
    assert choice.may_use(ALL_THREADS, stepping_path.MIN_PARTICLES_FOR_THREADS)
    with pytest.raises(ValueError, match="stepping path"):
        SteppingPath(forced="two threads")


def test_a_trial_on_shared_cpus_keeps_one_thread_until_the_next():
    """Another run holds a core while the trial times the lanes: their launches get less than
    SHARED_CPU_FRACTION of a CPU per lane. Even where they looked faster (timed while the other
    run waited), one thread is kept, and no trial comes again before RETRIAL_SECONDS although
    one thread is slower than the lanes looked."""
    clock = Clock()
    choice = SteppingPath(forced=None, clock=clock)
    trial(choice, 5000, {ONE_THREAD: 120.0, ALL_THREADS: 75.0}, clock, cpu_share=SHARED_CPU_FRACTION * 0.99)
    assert choice.chosen == ONE_THREAD and choice.history[-1]["shared_cpus"]
    start = clock.now
    while clock.now - start < 0.99 * RETRIAL_SECONDS:
        assert choice.next(5000) == ONE_THREAD and choice.trial is None
        step(choice, ONE_THREAD, 120.0, clock)
    clock.now = start + RETRIAL_SECONDS  # the other run may have ended: time both again
    trial(choice, 5000, {ONE_THREAD: 120.0, ALL_THREADS: 75.0}, clock, cpu_share=SHARED_CPU_FRACTION * 1.01)
    assert choice.chosen == ALL_THREADS and not choice.history[-1]["shared_cpus"]


def test_the_chosen_lanes_starved_fall_back_to_one_thread_within_the_check_window():
    """A run chose the lanes on an idle machine; a short launch that got 0.55 of its CPUs (the
    threads' wake-up) is no evidence, but when another program then takes a core, the lanes'
    share over SHARED_CHECK_SECONDS falls and the run goes to one thread within that window, and
    stays there (no trial) until RETRIAL_SECONDS later. A forced --threads N never falls back."""
    clock = Clock()
    choice = SteppingPath(forced=None, clock=clock)
    trial(choice, 5000, {ONE_THREAD: 120.0, ALL_THREADS: 75.0}, clock)
    for share in [0.55] + [0.99] * round(2 * SHARED_CHECK_SECONDS / STRETCH_SECONDS):
        assert choice.next(5000) == ALL_THREADS
        step(choice, ALL_THREADS, 75.0, clock, cpu_share=share)
    start = clock.now
    while choice.next(5000) == ALL_THREADS:
        step(choice, ALL_THREADS, 400.0, clock, cpu_share=0.55)
    assert clock.now - start <= SHARED_CHECK_SECONDS + 1e-9
    assert choice.history[-1]["shared_cpus"] and choice.history[-1]["cpu_share"] < SHARED_CPU_FRACTION
    start = clock.now
    while clock.now - start < 0.99 * RETRIAL_SECONDS:
        assert choice.next(5000) == ONE_THREAD and choice.trial is None
        step(choice, ONE_THREAD, 120.0, clock)
    forced = SteppingPath(forced=ALL_THREADS, clock=clock)
    for _ in range(round(2 * SHARED_CHECK_SECONDS / STRETCH_SECONDS)):
        step(forced, ALL_THREADS, 400.0, clock, cpu_share=0.5)
    assert forced.next(5000) == ALL_THREADS


def test_a_launch_in_a_trial_is_short_and_outside_it_as_long_as_asked():
    clock = Clock()
    choice = SteppingPath(forced=None, clock=clock)
    choice.next(5000)
    assert choice.trial is not None
    assert choice.particle_steps_per_launch(2_000_000) == TRIAL_PARTICLE_STEPS_PER_LAUNCH
    trial(choice, 5000, {ONE_THREAD: 120.0, ALL_THREADS: 75.0}, clock)
    assert choice.particle_steps_per_launch(2_000_000) == 2_000_000
