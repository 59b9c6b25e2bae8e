"""The time axis of a stream: duplicates, steps back, gaps, resets."""

import math

from messages.types import FLAG_GAP, FLAG_INVALID_INPUT
from nodes.filter import StreamClock


def feed(clock, stamps, seqs=None):
    seqs = seqs or list(range(1, len(stamps) + 1))
    return [clock.observe(t, s, publisher=7) for t, s in zip(stamps, seqs)]


def test_regular_stream_is_accepted_without_flags():
    d = feed(StreamClock(), [i / 30 for i in range(10)])
    assert all(x.action == "accept" and x.missing == 0 and x.flags == 0 for x in d)


def test_duplicates_and_small_steps_back_are_dropped_large_ones_reset():
    c = StreamClock()
    feed(c, [i / 30 for i in range(10)])
    assert c.observe(9 / 30, 11, 7).action == "drop"                 # duplicate stamp
    back = c.observe(8 / 30, 12, 7)
    assert back.action == "drop" and back.flags & FLAG_INVALID_INPUT and "back" in back.reason
    reset = c.observe(-5.0, 13, 7)                                     # a replay looping to its start
    assert reset.action == "reset" and reset.flags & FLAG_GAP
    assert c.observe(-5.0 + 1 / 30, 14, 7).action == "accept"


def test_gaps_are_counted_from_time_and_flagged_from_sequence_numbers():
    c = StreamClock()
    feed(c, [i / 30 for i in range(10)])
    gap = c.observe(12 / 30, 11, 7)           # frames 10 and 11 missing
    assert gap.action == "accept" and gap.missing == 2 and gap.flags & FLAG_GAP
    seq_gap = c.observe(13 / 30, 15, 7)       # on time, but the publisher's seq jumped
    assert seq_gap.missing == 0 and seq_gap.flags & FLAG_GAP
    other = c.observe(14 / 30, 1, 8)          # a restarted publisher starts its seq again
    assert other.flags == 0


def test_a_long_gap_resets_and_bad_stamps_are_dropped():
    c = StreamClock(rate_hz=30.0, max_gap_frames=10)
    feed(c, [0.0, 1 / 30])
    assert c.observe(2.0, 3, 7).action == "reset"
    assert c.observe(math.nan, 4, 7).action == "drop"
    assert c.observe(math.inf, 5, 7).action == "drop"
