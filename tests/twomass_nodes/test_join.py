"""SampleJoin gathers one sample's inputs (lockstep) or keeps the newest (real time)."""

from __future__ import annotations

from twomass_nodes.join import SampleJoin, Values

TS = 1_000_000  # ns


class Steps:
    """A step function that records what it was given; ``accept`` False holds the sample."""

    def __init__(self) -> None:
        """No steps yet."""
        self.calls: list[tuple[int, dict[str, Values]]] = []
        self.accept = True

    def __call__(self, t: int, values: dict[str, Values]) -> bool:
        """Record one step."""
        self.calls.append((t, dict(values)))
        return self.accept

    @property
    def times(self) -> list[int]:
        """The stamps stepped, in order."""
        return [t for t, _ in self.calls]


def _join(steps: Steps, *, realtime: bool = False, first_t: int | None = 0) -> SampleJoin:
    join = SampleJoin(steps, Ts_ns=TS, realtime=realtime, first_t=first_t)
    join.add("ref")
    join.add("meas")
    return join


def test_steps_once_every_required_input_of_the_sample_is_there() -> None:
    """Sample 0 runs when its last input arrives, with both values, then waits for sample 1."""
    steps = Steps()
    join = _join(steps)
    join.offer("ref", 0, (1.0,))
    assert steps.calls == [] and join.missing() == ["meas"]
    join.offer("meas", 0, (2.0,))
    assert steps.calls == [(0, {"ref": (1.0,), "meas": (2.0,)})]
    assert join.next_t == TS and sorted(join.missing()) == ["meas", "ref"]


def test_samples_step_in_order_whatever_order_they_arrive_in() -> None:
    """Inputs of later samples wait; completing sample 0 steps every complete one after it."""
    steps = Steps()
    join = _join(steps)
    for t in (TS, 2 * TS):
        join.offer("ref", t, (float(t),))
        join.offer("meas", t, (float(t),))
    join.offer("ref", 0, (0.0,))
    assert steps.calls == []
    join.offer("meas", 0, (0.0,))
    assert steps.times == [0, TS, 2 * TS] and join.next_t == 3 * TS


def test_old_and_repeated_stamps_are_ignored() -> None:
    """A value older than the sample waited for (a repeat, replayed history) is dropped."""
    steps = Steps()
    join = _join(steps)
    join.offer("ref", 0, (0.0,))
    join.offer("meas", 0, (0.0,))
    join.offer("ref", 0, (9.0,))  # sample 0 again: done already
    join.offer("meas", TS, (1.0,))
    assert not join.has("ref", 0) and join.missing() == ["ref"]
    join.offer("ref", TS, (1.0,))
    assert steps.calls[-1] == (TS, {"ref": (1.0,), "meas": (1.0,)})


def test_an_optional_input_is_passed_when_there_and_never_waited_for() -> None:
    """An optional input joins the values of its sample if it came, else the step runs without."""
    steps = Steps()
    join = _join(steps)
    join.add("extra", required=False)
    join.offer("extra", 0, (5.0,))
    join.offer("ref", 0, (0.0,))
    join.offer("meas", 0, (0.0,))
    join.offer("ref", TS, (1.0,))
    join.offer("meas", TS, (1.0,))
    assert steps.calls == [(0, {"extra": (5.0,), "ref": (0.0,), "meas": (0.0,)}),
                           (TS, {"ref": (1.0,), "meas": (1.0,)})]


def test_require_makes_an_input_required_from_the_next_step_on() -> None:
    """``require(name, True)`` makes the join wait for it; ``False`` stops waiting."""
    steps = Steps()
    join = _join(steps)
    join.add("fb", required=False)
    join.require("fb", True)
    join.offer("ref", 0, (0.0,))
    join.offer("meas", 0, (0.0,))
    assert steps.calls == [] and join.missing() == ["fb"]
    join.require("fb", False)
    join.try_step()
    assert steps.times == [0]
    join.require("unknown", True)  # not expected: nothing changes
    assert "unknown" not in join.missing()


def test_a_step_that_returns_false_keeps_the_join_at_that_sample() -> None:
    """False from ``step``: the node holds sample t (its values went with the call) and the
    join stays at t, so later samples wait; t's inputs offered again step it again."""
    steps = Steps()
    steps.accept = False
    join = _join(steps)
    join.offer("ref", 0, (0.0,))
    join.offer("meas", 0, (0.0,))
    join.offer("ref", TS, (1.0,))
    join.offer("meas", TS, (1.0,))
    assert steps.times == [0] and join.next_t == 0 and not join.has("ref", 0)
    assert join.has("ref", TS)
    steps.accept = True
    join.offer("ref", 0, (0.0,))
    join.offer("meas", 0, (0.0,))
    assert steps.times == [0, 0, TS] and join.next_t == 2 * TS


def test_paused_gathers_without_stepping() -> None:
    """Paused (not started yet): inputs are kept, the step runs once unpaused."""
    steps = Steps()
    join = _join(steps)
    join.paused = True
    join.offer("ref", 0, (0.0,))
    join.offer("meas", 0, (0.0,))
    assert steps.calls == [] and join.has("ref", 0) and join.has("meas", 0)
    join.paused = False
    join.try_step()
    assert steps.times == [0]


def test_without_first_t_the_first_stamp_offered_begins() -> None:
    """``first_t=None``: the join starts at whatever sample it sees first."""
    steps = Steps()
    join = _join(steps, first_t=None)
    join.offer("ref", 7 * TS, (0.0,))
    assert join.next_t == 7 * TS
    join.offer("meas", 7 * TS, (0.0,))
    assert steps.times == [7 * TS]


def test_drop_and_rename() -> None:
    """A dropped input is no longer waited for or kept; a renamed one keeps what it gathered."""
    steps = Steps()
    join = _join(steps)
    join.add("next", required=False)
    join.offer("next", 0, (3.0,))
    join.rename("next", "fb")
    assert join.has("fb", 0) and not join.has("next", 0)
    join.offer("next", 0, (4.0,))  # no longer expected under its old name: ignored
    join.drop("meas")
    join.offer("meas", 0, (2.0,))
    assert join.missing() == ["ref"]
    join.offer("ref", 0, (1.0,))
    assert steps.calls == [(0, {"ref": (1.0,), "fb": (3.0,)})]


def test_waiting_since_marks_the_first_input_of_the_sample_waited_for() -> None:
    """Set when sample next_t's first input arrives, cleared once it stepped."""
    steps = Steps()
    join = _join(steps)
    assert join.waiting_since is None
    join.offer("ref", TS, (1.0,))  # a later sample: nobody waits for it yet
    assert join.waiting_since is None
    join.offer("ref", 0, (0.0,))
    assert join.waiting_since is not None
    join.offer("meas", 0, (0.0,))
    # Sample 1 is next and one of its inputs is here already: its wait began.
    assert join.next_t == TS and join.waiting_since is not None
    join.offer("meas", TS, (1.0,))
    assert join.next_t == 2 * TS and join.waiting_since is None


def test_realtime_keeps_the_newest_value_and_never_steps() -> None:
    """Real time: each input holds its newest (stamp, values); the node steps on its clock."""
    steps = Steps()
    join = _join(steps, realtime=True)
    assert join.newest("ref") is None
    join.offer("ref", 0, (0.0,))
    join.offer("ref", 2 * TS, (2.0,))
    join.offer("meas", TS, (1.0,))
    assert join.newest("ref") == (2 * TS, (2.0,)) and join.newest("meas") == (TS, (1.0,))
    assert steps.calls == []
