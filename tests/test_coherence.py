"""SYNC attribution: a pose is six TPDOs that answered the same SYNC, never two SYNCs mixed."""

import itertools

from armcal.drivers.coherence import SyncAssembler

NODES = (1, 2, 3, 4, 5, 6)


def feed(assembler, events):
    """Events are ("S", counter) or (node, counts); returns the windows closed."""
    closed = []
    for t, (what, value) in enumerate(events):
        if what == "S":
            window = assembler.on_sync(value, float(t))
            if window is not None:
                closed.append(window)
        else:
            assembler.on_tpdo(what, value, float(t))
    return closed


def answers(counter, nodes=NODES, order=None):
    order = order or nodes
    return [(n, counter * 100 + n) for n in order if n in nodes]


def test_in_order_windows_are_coherent():
    events = [("S", 1), *answers(1), ("S", 2), *answers(2), ("S", 3)]
    windows = feed(SyncAssembler(NODES, counter_overflow=240), events)
    assert [w.coherent for w in windows] == [True, True]
    assert windows[1].counts == {n: 200 + n for n in NODES}
    assert windows[1].counter == 2


def test_reordered_within_a_window_is_still_coherent():
    for order in itertools.islice(itertools.permutations(NODES), 0, 720, 97):
        events = [("S", 7), *answers(7, order=order), ("S", 8)]
        (window,) = feed(SyncAssembler(NODES), events)
        assert window.coherent and window.counts[3] == 703


def test_dropped_tpdo_loses_the_pose_and_names_the_node():
    events = [("S", 1), *answers(1, nodes=(1, 2, 3, 5, 6)), ("S", 2), *answers(2), ("S", 3)]
    first, second = feed(SyncAssembler(NODES), events)
    assert not first.coherent and first.missing == (4,)
    assert second.coherent


def test_late_answer_is_not_mixed_into_the_next_pose():
    # Node 3's answer to SYNC 1 arrives after SYNC 2, then its answer to SYNC 2 as well.
    events = [("S", 1), *answers(1, nodes=(1, 2, 4, 5, 6)), ("S", 2), (3, 103), *answers(2)]
    events.append(("S", 3))
    first, second = feed(SyncAssembler(NODES), events)
    assert first.missing == (3,)
    assert not second.coherent and second.duplicated == {3}


def test_missed_own_sync_echo_drops_the_merged_window():
    events = [("S", 1), *answers(1), *answers(2), ("S", 3), *answers(3), ("S", 4)]
    first, second = feed(SyncAssembler(NODES, counter_overflow=240), events)
    assert first.skipped_syncs == 1 and not first.coherent
    assert second.coherent


def test_counter_wraps_at_overflow_without_a_gap():
    events = [("S", 240), *answers(240), ("S", 1), *answers(1), ("S", 2)]
    windows = feed(SyncAssembler(NODES, counter_overflow=240), events)
    assert all(w.coherent for w in windows)


def test_sync_window_rejects_tpdo_that_came_too_late():
    assembler = SyncAssembler(NODES, sync_window_s=0.5)
    assembler.on_sync(1, 10.0)
    for n in NODES:
        assembler.on_tpdo(n, n, 10.1 if n != 6 else 10.7)
    window = assembler.on_sync(2, 11.0)
    assert window.late == {6} and not window.coherent


def test_tpdos_before_the_first_sync_are_ignored():
    assembler = SyncAssembler(NODES)
    feed(assembler, answers(1))
    assert assembler.stray_tpdos == 6
    assert assembler.on_sync(1, 0.0) is None


def test_bad_frame_makes_the_window_incoherent():
    assembler = SyncAssembler(NODES)
    feed(assembler, [("S", 1), *answers(1, nodes=(1, 2, 3, 4, 5))])
    assembler.mark_bad(6)
    window = assembler.on_sync(2, 9.0)
    assert window.bad == {6} and window.missing == () and not window.coherent
