"""sim_plant's pacing rules (jethr2_sim.pacing), without ROS: a small stand-in plant does
what the Pacer says, as the node does."""
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jethr2_sim.pacing import ANSWERED_TOPICS, REALTIME_CATCH_UP, Action, Pacer

PERIOD = 4_000_000  # 250 Hz
RESEND = 50_000_000
TIMEOUT = 2_000_000_000
STEPS = (Action.STEP, Action.STEP_UNANSWERED)
JOINTS, FANS = ANSWERED_TOPICS


class Plant:
    """Publishes a sample per step, stamped one period later than the last."""

    def __init__(self, mode):
        self.pacer = Pacer(mode, PERIOD, RESEND, TIMEOUT)
        self.stamp_ns = 0
        self.steps = 0
        self.resends = 0

    def poll(self, wall_ns, paused=False):
        action = self.pacer.poll(wall_ns, paused)
        if action in STEPS:
            self.steps += 1
            self.stamp_ns += PERIOD
            self.pacer.published(self.stamp_ns, wall_ns)
        elif action is Action.RESEND:
            self.resends += 1
            self.pacer.published(self.stamp_ns, wall_ns)
        return action

    def answer_both(self, stamp_ns=None):
        stamp = self.stamp_ns if stamp_ns is None else stamp_ns
        return [self.pacer.answer(topic, stamp) for topic in ANSWERED_TOPICS]


def started(mode):
    """A plant that published its first sample at wall 0 and got it answered (lockstep)."""
    plant = Plant(mode)
    assert plant.poll(0, paused=True) is Action.STEP  # the first sample, even paused
    plant.answer_both()
    return plant


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match='warp'):
        Pacer('warp', PERIOD, RESEND, TIMEOUT)


def test_lockstep_steps_only_once_both_commands_answered_the_sample():
    plant = started('lockstep')
    assert plant.poll(1) is Action.STEP
    stamp = plant.stamp_ns
    assert plant.poll(2) is Action.WAIT
    assert plant.pacer.answer(JOINTS, stamp)
    assert plant.poll(3) is Action.WAIT  # fan_commands still owes its answer
    assert plant.pacer.answer(FANS, stamp - PERIOD)  # an old answer does not count
    assert plant.poll(4) is Action.WAIT
    assert plant.pacer.answer(FANS, stamp)
    assert plant.poll(5) is Action.STEP
    assert plant.poll(6) is Action.WAIT
    assert plant.pacer.counters == {'lockstep_resends': 0, 'lockstep_timeouts': 0,
                                    'commands_stamped_ahead': 0}


def test_through_an_imu_dropout_lockstep_steps_in_real_time_then_waits_again():
    """No sample published, none to answer: the plant neither races nor stalls."""
    plant = started('lockstep')
    assert plant.poll(1) is Action.STEP
    plant.answer_both()
    pacer = plant.pacer
    assert pacer.poll(2, False) is Action.STEP  # this sample is withheld, not published
    plant.stamp_ns += PERIOD
    pacer.withheld(2)
    assert pacer.poll(3, False) is Action.WAIT  # one period of wall time first
    assert pacer.poll(2 + PERIOD, False) is Action.STEP
    pacer.withheld(2 + PERIOD)
    assert pacer.poll(3 + PERIOD, False) is Action.WAIT
    assert pacer.poll(2 + 2 * PERIOD, False) is Action.STEP
    plant.stamp_ns += 2 * PERIOD
    pacer.published(plant.stamp_ns, 2 + 2 * PERIOD)  # the IMU is back
    assert pacer.poll(10 * PERIOD, False) is Action.WAIT  # lockstep again
    plant.answer_both()
    assert pacer.poll(10 * PERIOD, False) is Action.STEP


def test_an_answer_to_no_published_sample_is_counted_and_lets_nothing_run_ahead():
    plant = started('lockstep')
    plant.poll(1)
    assert plant.answer_both(plant.stamp_ns + PERIOD) == [False, False]
    assert plant.pacer.counters['commands_stamped_ahead'] == 2
    assert plant.poll(2) is Action.WAIT


def test_before_the_first_answer_lockstep_runs_in_real_time():
    plant = Plant('lockstep')
    for wall in range(0, 100 * PERIOD, PERIOD // 4):
        plant.poll(wall)
    assert plant.steps == 100
    assert plant.resends == 0


def test_a_controller_that_answers_behind_the_real_time_plant_engages_lockstep():
    plant = Plant('lockstep')
    for wall in range(0, 10 * PERIOD, PERIOD):
        plant.poll(wall)
    assert plant.answer_both(plant.stamp_ns - 3 * PERIOD) == [True, True]  # a late answer
    wall = 10 * PERIOD
    assert [plant.poll(wall + k * PERIOD) for k in range(5)] == [Action.WAIT] * 5
    plant.answer_both()
    assert plant.poll(wall + 5 * PERIOD) is Action.STEP
    assert plant.poll(wall + 6 * PERIOD) is Action.WAIT


def test_one_topic_answering_alone_does_not_engage_lockstep():
    plant = Plant('lockstep')
    plant.poll(0)
    assert plant.pacer.answer(JOINTS, plant.stamp_ns)  # say, a test publishing joints only
    assert plant.poll(PERIOD) is Action.STEP


@pytest.mark.parametrize('boot_ns', [0, 5 * 10**12])  # a steady clock counts from boot
def test_a_lost_answer_is_resent_then_stepped_over_never_deadlocked(boot_ns):
    plant = started('lockstep')
    plant.poll(boot_ns)
    for timeouts in (1, 2):
        sent = boot_ns + (timeouts - 1) * TIMEOUT
        waited = [plant.poll(wall) for wall in range(sent + RESEND // 2, sent + TIMEOUT, RESEND // 2)]
        assert Action.STEP not in waited and Action.STEP_UNANSWERED not in waited
        # one resend per resend period, not one per poll
        assert TIMEOUT // RESEND - 1 <= waited.count(Action.RESEND) <= TIMEOUT // RESEND
        # the resends restart the resend clock, not the timeout: the plant steps on
        assert plant.poll(sent + TIMEOUT) is Action.STEP_UNANSWERED
        assert plant.pacer.counters['lockstep_timeouts'] == timeouts
    assert plant.pacer.counters['lockstep_resends'] == plant.resends


def test_a_first_sample_stamped_zero_is_not_taken_for_answered():
    pacer = Pacer('lockstep', PERIOD, RESEND, TIMEOUT)
    assert pacer.poll(0, paused=True) is Action.STEP
    pacer.published(0, 0)
    assert not pacer.answered()
    assert pacer.poll(RESEND, paused=True) is Action.RESEND


def test_a_resend_that_is_answered_steps():
    plant = started('lockstep')
    plant.poll(0)
    assert plant.poll(RESEND) is Action.RESEND
    plant.answer_both()
    assert plant.poll(RESEND + 1) is Action.STEP


@pytest.mark.parametrize('mode', ['lockstep', 'realtime', 'fast'])
def test_paused_nothing_steps_and_an_unanswered_sample_is_resent(mode):
    plant = started(mode)
    assert plant.poll(PERIOD) is Action.STEP  # a sample nobody answers
    actions = {plant.poll(wall, paused=True)
               for wall in range(PERIOD + 1, 10 * TIMEOUT, RESEND // 3)}
    assert actions == {Action.WAIT, Action.RESEND}
    plant.answer_both()
    assert plant.poll(10 * TIMEOUT, paused=True) is Action.WAIT  # answered: nothing to resend
    assert plant.poll(10 * TIMEOUT + 1) in STEPS  # released


def test_fast_steps_whenever_asked():
    plant = started('fast')
    assert all(plant.poll(wall) is Action.STEP for wall in range(1, 1000))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 30 * PERIOD), min_size=1, max_size=300))
def test_realtime_never_runs_ahead_of_the_wall_clock(gaps):
    plant = Plant('realtime')
    wall = 0
    assert plant.poll(wall) is Action.STEP
    for gap in gaps:
        wall += gap
        while plant.poll(wall) is Action.STEP:
            pass  # the node steps until told to wait
        assert plant.steps <= wall // PERIOD + 1
        # and it keeps up, dropping at most the catch-up allowance after a stall
        assert plant.steps >= min(wall // PERIOD + 1, REALTIME_CATCH_UP)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(
    st.integers(0, 3 * RESEND),  # wall time to the next event
    st.sampled_from(['poll', JOINTS, FANS, 'pause', 'resume']),
    st.integers(-2, 1)), max_size=200))  # answered stamp, in periods from the latest sample
def test_lockstep_never_steps_ahead_of_an_answer(events):
    plant = started('lockstep')
    answered = {topic: plant.stamp_ns for topic in ANSWERED_TOPICS}
    wall, paused, sent_wall = 0, False, 0
    for gap, what, offset in events:
        wall += gap
        if what in answered:
            stamp = plant.stamp_ns + offset * PERIOD
            if plant.pacer.answer(what, stamp):
                answered[what] = max(answered[what], stamp)
            else:
                assert stamp > plant.stamp_ns
            continue
        if what in ('pause', 'resume'):
            paused = what == 'pause'
            continue
        stamp_before = plant.stamp_ns
        action = plant.poll(wall, paused)
        if action is Action.STEP:
            assert not paused
            assert min(answered.values()) >= stamp_before
        elif action is Action.STEP_UNANSWERED:
            assert not paused and wall - sent_wall >= TIMEOUT
        if action in STEPS:
            sent_wall = wall
