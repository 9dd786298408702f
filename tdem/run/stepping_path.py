"""Which way a scene steps on the CPU — on one thread or on all of Taichi's threads — chosen by
measuring both on the run's own steps.

Both ways compute the same numbers bit for bit (:mod:`tdem.engine.integrate`), so the choice is
one of speed alone, and which is faster depends on more than the particle count: the cores'
cost of waking a thread, what else runs on the machine (a second study run, a pytest worker),
how the work spreads over the particles. So the default does not guess: when a scene reaches a
new size class (:data:`SIZE_CLASS_FACTOR`), every :data:`RETRIAL_SECONDS` of wall time, and when
the chosen way has become slower than the other was (:data:`RETRIAL_FACTOR`), it times both ways
in turn (:data:`TRIAL_ROUNDS` × :data:`TRIAL_SECONDS` each) and keeps the faster, in nanoseconds
per particle-step of everything the stepping does (launches, neighbour rebuilds, the forces
after them). A trial costs a fraction of a second of the slower way; the numbers do not depend
on it.

When the CPUs are shared (another program, a second run, holds a core) the lanes of the
all-threads way wait for a lane that is not running, and that way collapses. The lanes spin
while they wait, so the process's CPU time over a launch is the lanes' count times its wall
time only while every lane runs. All-threads launches that got less than
:data:`SHARED_CPU_FRACTION` of that (over a trial; over the last :data:`SHARED_CHECK_SECONDS` of
the chosen way) ran on shared CPUs: the trial keeps one thread, the chosen lanes fall back to it
at once, until the next trial. (A single short launch is no evidence: waking the threads can
cost it a fifth of its time on an idle machine.)

``--threads 1`` forces one thread, ``--threads N`` (N ≥ 2) forces N threads; only the default
(the CPUs the process may use, no ``--threads``) chooses.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

ONE_THREAD = "one thread"
ALL_THREADS = "all threads"
PATHS = (ONE_THREAD, ALL_THREADS)
# A trial is due again once the particle count has changed by this factor since the last one.
SIZE_CLASS_FACTOR = 1.25
# ... or after this much wall time (s): the machine's load may have changed (another run started).
RETRIAL_SECONDS = 120.0
# A trial times the two ways in turn, this many rounds, each way this long (s) a round (a launch
# under way when it is reached ends it): a passing slowdown of the shared machine then falls on
# both ways, not on one.
TRIAL_ROUNDS = 2
TRIAL_SECONDS = 0.15
# A launch in a trial holds at most this many particle-steps (tens of milliseconds on one thread),
# so that a trial of a way that collapses on shared CPUs ends soon after its time (s).
TRIAL_PARTICLE_STEPS_PER_LAUNCH = 200_000
# Between trials the chosen way keeps being timed: when its cost over the last RUNNING_SECONDS (s)
# exceeds the other way's in the last trial by this factor, a trial comes at once.
RUNNING_SECONDS = 2.0
RETRIAL_FACTOR = 1.15
# All-threads launches whose lanes got less than this fraction of a CPU each (the process's CPU
# time over lanes × the wall time) had a lane descheduled: the CPUs are shared (module doc).
# Measured on the idle 2-core machine: 0.97-0.99 over a trial, 0.99 per long launch; with a
# second program on the cores 0.5-0.67.
SHARED_CPU_FRACTION = 0.8
# The chosen lanes are judged on their last this many seconds of launches (wall, s).
SHARED_CHECK_SECONDS = 0.25
# Below this many particles one thread is taken without a trial: a lane's share is a few chunks
# (tdem.engine.integrate.PARTICLES_PER_CHUNK), and the scene costs milliseconds a launch.
MIN_PARTICLES_FOR_THREADS = 256


@dataclass
class Trial:
    """Seconds and particle-steps measured each way in the trial under way, in rounds."""

    seconds: dict = field(default_factory=lambda: {path: 0.0 for path in PATHS})
    particle_steps: dict = field(default_factory=lambda: {path: 0 for path in PATHS})
    cpu_seconds: float = 0.0  # the all-threads launches' CPU share × their seconds

    def path(self) -> str | None:
        """The way to time now (each in turn, round after round), or None when the trial is done."""
        for round_number in range(1, TRIAL_ROUNDS + 1):
            for path in PATHS:
                if self.seconds[path] < round_number * TRIAL_SECONDS:
                    return path
        return None

    def ns_per_particle_step(self, path: str) -> float:
        return 1e9 * self.seconds[path] / max(self.particle_steps[path], 1)

    def cpu_share(self) -> float:
        """The all-threads launches' CPUs per lane over the trial."""
        return self.cpu_seconds / max(self.seconds[ALL_THREADS], 1e-300)


class SteppingPath:
    """The way the next stretch of steps runs (:data:`ONE_THREAD` or :data:`ALL_THREADS`):
    ``forced`` (one of them), or chosen by measurement when ``forced`` is None.

    >>> choice = SteppingPath(forced=None)
    >>> path = choice.next(n_particles)        # then step that way and report it:
    >>> choice.record(path, n_particles * steps, seconds)
    """

    def __init__(self, forced: str | None, clock=time.perf_counter):
        if forced is not None and forced not in PATHS:
            raise ValueError(f"stepping path must be one of {PATHS}, got {forced!r}")
        self.forced = forced
        self.clock = clock
        self.chosen = ONE_THREAD
        self.trial: Trial | None = None
        self.trial_particles = 0  # particle count at the last trial (0: none yet)
        self.trial_end = -float("inf")  # wall time of the last trial's end, s
        self.cost: dict[str, float] = {}  # ns per particle-step each way in the last trial
        self.running: list[tuple[float, int, float]] = []  # the chosen way's latest (seconds,
        #                                                    particle-steps, CPU share × seconds)
        self.history: list[dict] = []  # one record per finished trial

    def may_use(self, path: str, most_particles: int) -> bool:
        """Whether a scene of at most ``most_particles`` may step ``path``."""
        if self.forced is not None:
            return self.forced == path
        return path == ONE_THREAD or most_particles >= MIN_PARTICLES_FOR_THREADS

    def next(self, n_particles: int) -> str:
        """The way to step ``n_particles`` particles now."""
        if self.forced is not None:
            return self.forced
        if n_particles < MIN_PARTICLES_FOR_THREADS:
            return ONE_THREAD
        if self.trial is None and self._trial_due(n_particles):
            self.trial = Trial()
            self.trial_particles = n_particles
            self.running = []
        if self.trial is not None:
            return self.trial.path()
        return self.chosen

    def particle_steps_per_launch(self, most: int) -> int:
        """How many particle-steps the next launch may hold, ``most`` outside a trial."""
        return min(most, TRIAL_PARTICLE_STEPS_PER_LAUNCH) if self.trial is not None else most

    def _trial_due(self, n_particles: int) -> bool:
        if not self.trial_particles:
            return True
        ratio = n_particles / self.trial_particles
        return (ratio >= SIZE_CLASS_FACTOR or ratio <= 1.0 / SIZE_CLASS_FACTOR
                or self.clock() - self.trial_end >= RETRIAL_SECONDS or self._chosen_has_slowed())

    def _chosen_has_slowed(self) -> bool:
        """The chosen way's cost over the last RUNNING_SECONDS beyond RETRIAL_FACTOR × the other
        way's in the last trial (the machine's load changed, or the trial was unlucky)."""
        seconds = sum(entry[0] for entry in self.running)
        if seconds < RUNNING_SECONDS or len(self.cost) < len(PATHS):
            return False
        running = 1e9 * seconds / max(sum(entry[1] for entry in self.running), 1)
        other = min(cost for path, cost in self.cost.items() if path != self.chosen)
        return running > RETRIAL_FACTOR * other

    def record(self, path: str, particle_steps: int, seconds: float, cpu_share: float = 1.0):
        """``particle_steps`` stepped ``path`` in ``seconds`` (wall); ``cpu_share``: of an
        all-threads launch, the process's CPU time over it / (lanes × its wall time)."""
        trial = self.trial
        if trial is None:
            if path == self.chosen:
                self.running.append((seconds, particle_steps, cpu_share * seconds))
                while sum(entry[0] for entry in self.running[1:]) >= RUNNING_SECONDS:
                    self.running.pop(0)
                share = self._recent_cpu_share() if path == ALL_THREADS and self.forced is None else None
                if share is not None and share < SHARED_CPU_FRACTION:
                    self.chosen = ONE_THREAD  # at once, until the next trial
                    self.cost[ALL_THREADS] = float("inf")  # no trial sooner for one thread's cost
                    self.running = []
                    self.trial_end = self.clock()
                    self.history.append({"particles": self.trial_particles, "chosen": ONE_THREAD,
                                         "shared_cpus": True, "cpu_share": share})
            return
        if path != trial.path():
            return
        trial.seconds[path] += seconds
        trial.particle_steps[path] += particle_steps
        if path == ALL_THREADS:
            trial.cpu_seconds += cpu_share * seconds
        if trial.path() is None:
            measured = {path: trial.ns_per_particle_step(path) for path in PATHS}
            shared = trial.cpu_share() < SHARED_CPU_FRACTION
            self.cost = dict(measured, **({ALL_THREADS: float("inf")} if shared else {}))
            self.chosen = min(PATHS, key=self.cost.get)
            self.history.append({"particles": self.trial_particles, "chosen": self.chosen,
                                 "shared_cpus": shared, "cpu_share": trial.cpu_share(),
                                 **{f"ns_per_particle_step_{path.replace(' ', '_')}": measured[path]
                                    for path in PATHS}})
            self.trial = None
            self.trial_end = self.clock()

    def _recent_cpu_share(self) -> float | None:
        """The chosen lanes' CPUs per lane over their last SHARED_CHECK_SECONDS (None before)."""
        seconds = cpu = 0.0
        for entry in reversed(self.running):
            seconds, cpu = seconds + entry[0], cpu + entry[2]
            if seconds >= SHARED_CHECK_SECONDS:
                return cpu / seconds
        return None
