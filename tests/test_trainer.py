import json
import math
import time

import numpy as np
import pytest

from mac_core.learning.config import TrainConfig
from mac_core.learning.records import COLUMNS
from mac_core.learning.trainer import Trainer, train
from mac_core.serving.slots import TrainingSlots, Worker
from mac_core.truth import exact

SMALL = TrainConfig(
    map="paper-6x6",
    t_max=8,
    lr_actor=0.01,
    lr_critic=0.01,
    lr_reward=0.01,
    seeds=(0, 1),
    budget=20_000,
    record_points=40,
    tau_points=5,
)


def _strip_wall(table):
    return {k: v for k, v in table.items() if k != "wall_time"}


def _assert_same(a: Trainer, b: Trainer):
    for ra, rb in zip(a.runs, b.runs, strict=True):
        np.testing.assert_array_equal(ra.state.theta, rb.state.theta)
        np.testing.assert_array_equal(ra.state.omega, rb.state.omega)
        assert ra.state.eta == rb.state.eta and ra.state.samples == rb.state.samples and ra.state.t == rb.state.t
    ta, tb = _strip_wall(a.table()), _strip_wall(b.table())
    for k in ta:
        np.testing.assert_array_equal(ta[k], tb[k], err_msg=k)


def test_train_records_every_column_for_every_run():
    res = train(SMALL)
    t = res.table()
    assert list(t) == ["method", "seed", *COLUMNS]
    n = {len(v) for v in t.values()}
    assert len(n) == 1
    for method in ("mac", "vanilla"):
        for seed in SMALL.seeds:
            sel = (t["method"] == method) & (t["seed"] == seed)
            assert sel.sum() == SMALL.record_points + 1
            assert t["samples"][sel][0] == 0 and t["samples"][sel][-1] >= SMALL.budget
            assert np.all(np.diff(t["samples"][sel]) > 0)
    finite = [c for c in COLUMNS if c != "tau_mix"]
    assert all(np.all(np.isfinite(t[c])) for c in finite)
    assert np.all(t["J"] <= res.j_star + 1e-12) and np.all(t["J"] > 0)


def test_same_seed_same_run_and_chunking_does_not_matter():
    a, b = Trainer(SMALL), Trainer(SMALL)
    a.advance(SMALL.budget)
    for n in (1, 777, 3_000, 50_000):
        b.advance(n)
    _assert_same(a, b)


def test_an_advance_stopped_early_moves_the_runs_furthest_behind_first():
    """A Worker's turn ends on time (`should_stop`), perhaps before every run has moved; the next turn starts
    with the runs that did not, so the runs stay level (and the page's "samples per run", their minimum, moves)."""
    tr = Trainer(TrainConfig(map="paper-6x6", seeds=(0, 1, 2), method="mac", budget=100_000))
    for turn in range(1, 7):
        calls = iter(range(10**6))
        tr.advance(1_000, should_stop=lambda calls=calls: next(calls) >= 1, workers=1)  # one kernel call a turn
        moved = sorted(r.state.samples > 0 for r in tr.runs)
        assert sum(moved) == min(turn, 3)
    assert all(2_000 <= r.state.samples < 2_100 for r in tr.runs)  # six turns: each run twice


def test_save_load_resume_is_bit_for_bit():
    a = Trainer(SMALL)
    a.advance(SMALL.budget)
    b = Trainer(SMALL)
    b.advance(7_321)
    saved = b.to_json()
    json.loads(saved)  # plain JSON, no pickle
    c = Trainer.from_json(saved)
    c.advance(SMALL.budget)
    _assert_same(a, c)


def test_step_is_one_iteration_per_run():
    tr = Trainer(SMALL)
    before = [(r.state.t, r.state.samples, len(r.records.columns["J"])) for r in tr.runs]
    tr.step()
    for (t, s, n), r in zip(before, tr.runs, strict=True):
        assert r.state.t == t + 1
        assert r.state.samples - s == (
            int(np.flatnonzero(r.state.rollout_counts)[0]) if r.method == "mac" else r.cfg.rollout
        )
        assert len(r.records.columns["J"]) == n + 1


def test_divergence_stops_runs_without_nan():
    cfg = SMALL.replace(lr_actor=1e3, lr_critic=1e3, lr_reward=1e3, budget=50_000)
    tr = Trainer(cfg)
    tr.advance(cfg.budget)
    assert tr.done
    assert all(" diverged at sample " in r.stop_reason for r in tr.runs)
    t = tr.table()
    assert all(np.all(np.isfinite(t[c])) for c in COLUMNS if c != "tau_mix")
    assert not np.any(np.isnan(t["tau_mix"]))


def _wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
        time.sleep(0.01)


def test_worker_runs_to_the_end_and_stops_on_request():
    tr = Trainer(SMALL)
    w = Worker(tr).start()
    w._thread.join(60)
    assert not w.running, "the worker did not finish a 20k-sample budget in 60 s"
    assert tr.done and not w.error
    assert all(
        r.state.samples >= SMALL.budget and len(r.records.columns["J"]) == SMALL.record_points + 1 for r in tr.runs
    )
    # a budget that would take minutes: the worker moves, stops promptly on request, and can be resumed
    tr2 = Trainer(SMALL.replace(budget=500_000_000))
    w2 = Worker(tr2).start()
    _wait_for(lambda: tr2.samples() > 0, 30, "the first samples")
    t0 = time.monotonic()
    w2.stop(timeout=10)
    assert not w2.running and time.monotonic() - t0 < 10 and not tr2.done and not w2.error
    s = tr2.samples()
    w3 = Worker(tr2).start()
    _wait_for(lambda: tr2.samples() > s, 30, "the resumed worker to move")
    w3.stop(timeout=10)
    assert not w3.running


def test_csv_has_a_header_and_a_row_per_record(tmp_path):
    res = train(SMALL.replace(method="mac", seeds=(0,)))
    path = tmp_path / "r.csv"
    res.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == ["method", "seed", *COLUMNS]
    assert len(lines) == 1 + SMALL.record_points + 1
    assert all(math.isfinite(float(x)) or x == "inf" for x in lines[1].split(",")[2:])


@pytest.mark.parametrize("features", ["tabular", "coords"])
def test_both_feature_kinds_train_their_critic(features):
    """The recorded critic error starts at ‖V‖ (ω = 0) and falls; with 'coords' it can never go below the best
    centred d-weighted fit of V by (row, col, 1) (weighted least squares, computed here), which is > 0: the
    approximation error shows. The last record is checked against exact.critic_error of the final state."""
    tr = Trainer(SMALL.replace(features=features, seeds=(0,), budget=200_000, lr_critic=0.05))
    tr.advance(tr.budget)
    run = tr.runs[0]
    err = np.asarray(run.records.columns["critic_error"])
    pi = exact.softmax(run.state.theta)
    assert err[-1] == pytest.approx(exact.critic_error(tr.mdp, pi, tr.phi, run.state.omega), rel=1e-8)
    assert err[-1] < err[0]
    d = exact.stationary_distribution(tr.mdp, pi)
    V, _ = exact.differential_values(tr.mdp, pi)
    w = np.sqrt(d)
    basis = np.column_stack([tr.phi, np.ones(len(V))])
    coef = np.linalg.lstsq(basis * w[:, None], V * w, rcond=None)[0]
    floor = float(np.sqrt(d @ (basis @ coef - V) ** 2))
    if features == "coords":
        assert floor > 0.05 and err[-1] >= floor * (1 - 1e-9), (err[0], err[-1], floor)
    else:
        assert floor < 1e-9 and err[-1] < 0.5 * err[0], (err[0], err[-1])  # one-hot features fit any V


def test_worker_stops_when_its_owner_has_gone():
    tr = Trainer(SMALL.replace(budget=50_000_000))
    present = [True]
    w = Worker(tr, alive=lambda: present[0], grace=0.2).start()
    _wait_for(lambda: tr.samples() > 0, 30, "the first samples")
    time.sleep(0.5)  # longer than the grace: an owner who is present keeps the worker going
    assert w.running
    present[0] = False
    w._thread.join(10)
    assert not w.running and not tr.done and not w.error


def test_throttled_worker_records_every_iteration():
    tr = Trainer(SMALL)
    w = Worker(tr, iterations_per_second=50).start()
    time.sleep(0.3)
    w.stop()
    n_iter = tr.runs[0].state.t
    assert 2 <= n_iter <= 30
    assert len(tr.runs[0].records.columns["J"]) == 1 + n_iter


def test_one_seed_of_mac_learns_the_paper_10x10():
    """paper-10x10, lr 0.005, T_max 16, constant SGD, reference-code levels, seed 0: >= 0.9 J* by 20M
    samples (measured: 0.9 J* first reached at 13-14M samples for seeds 0 and 1; 0.45 J* at 7M)."""
    cfg = TrainConfig(
        map="paper-10x10",
        method="mac",
        mlmc_variant="reference-code",
        t_max=16,
        lr_actor=0.005,
        lr_critic=0.005,
        lr_reward=0.005,
        seeds=(0,),
        budget=20_000_000,
        record_points=20,
        tau_points=0,
    )
    res = train(cfg)
    assert res.final("mac")[0] >= 0.9 * res.j_star


def test_big_grids_record_fewer_points():
    from mac_core.learning.trainer import record_schedule
    from mac_core.model.grid import empty_grid

    assert record_schedule(500, 40, 100) == (500, 40)
    assert record_schedule(500, 40, 900) == (500, 5)  # records in full up to 900 states, τ_mix 40 × (200/900)²
    assert record_schedule(500, 40, 3600) == (62, 0)  # 500 × (900/3600)^1.5; τ_mix not computed above 900
    assert record_schedule(20, 20, 900) == (20, 5)
    assert record_schedule(500, 40, 400) == (500, 10)
    tr = Trainer(TrainConfig(map=empty_grid(20), method="mac", seeds=(0,), budget=40_000, record_points=500))
    tr.advance(40_000)
    assert (tr.record_points, tr.tau_points) == (500, 10)  # 399 states: τ_mix 40 × (200 / 399)²
    assert len(tr.runs[0].records.columns["J"]) == tr.record_points + 1


def test_training_slots_take_turns_and_let_waiters_stop():
    """One slot, three Workers: at most one trains at any moment, all three move, Pause of a waiting one is prompt."""
    import threading
    import time

    slots = TrainingSlots(1)
    inside, most = [0], [0]
    guard = threading.Lock()
    trainers = [Trainer(SMALL.replace(budget=500_000_000, seeds=(0,), method="mac")) for _ in range(3)]
    for tr in trainers:  # count how many advance at once
        real = tr.advance

        def advance(*a, real=real, **k):
            with guard:
                inside[0] += 1
                most[0] = max(most[0], inside[0])
            try:
                real(*a, **k)
            finally:
                with guard:
                    inside[0] -= 1

        tr.advance = advance
    workers = [Worker(tr, slots=slots).start() for tr in trainers]
    deadline = time.monotonic() + 30
    while min(tr.samples() for tr in trainers) == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert slots.trainings == 3
    assert all(tr.samples() > 0 for tr in trainers), "a Worker never got a turn"
    assert most[0] == 1
    t0 = time.monotonic()
    for w in workers:
        w.stop()
    assert time.monotonic() - t0 < 5
    assert not any(w.running for w in workers) and slots.trainings == 0
    with pytest.raises(ValueError):
        TrainingSlots(0)


def test_a_first_turn_goes_ahead_of_the_workers_that_have_had_one():
    """One slot held, two waiting: a Worker's first turn is served before a returning one, and after the first
    turns queued before it; and a new Worker's page sees its first samples at once (`first_chunk`)."""
    import threading
    import time

    slots = TrainingSlots(1)
    assert slots.take(threading.Event())  # the slot is busy
    order = []

    def wait(name, first):
        assert slots.take(threading.Event(), first=first)
        order.append(name)
        slots.give_back()

    threads = []
    for name, first in (("returning", False), ("new 1", True), ("new 2", True)):
        threads.append(threading.Thread(target=wait, args=(name, first)))
        threads[-1].start()
        while len(slots._queue) < len(threads):
            time.sleep(0.001)
    slots.give_back()
    for t in threads:
        t.join(10)
    assert order == ["new 1", "new 2", "returning"]
    tr = Trainer(SMALL.replace(budget=500_000_000, seeds=(0,), method="mac"))
    w = Worker(tr, slots=TrainingSlots(1)).start()
    assert w.first_chunk.wait(10) and tr.samples() > 0
    w.stop()


# -- random streams, save format 2, the custom MDP --------------------------------------------------------
def test_a_seed_and_method_give_the_same_run_whichever_methods_run():
    """Streams are keyed by the method's name: vanilla seed 1 alone is vanilla seed 1 inside "both"."""
    both = Trainer(SMALL)
    both.advance(SMALL.budget)
    for method in ("vanilla", "mac"):
        alone = Trainer(SMALL.replace(method=method, seeds=(1,)))
        alone.advance(SMALL.budget)
        ra = alone.runs[0]
        rb = next(r for r in both.runs if (r.method, r.seed) == (method, 1))
        np.testing.assert_array_equal(ra.state.theta, rb.state.theta)
        assert ra.state.eta == rb.state.eta and ra.state.samples == rb.state.samples
        for k in COLUMNS:
            if k != "wall_time":
                assert ra.records.columns[k] == rb.records.columns[k], k


def test_streams_of_two_methods_and_two_seeds_differ():
    tr = Trainer(SMALL)
    starts = {tuple(np.asarray(r.state.rng).tolist()) for r in tr.runs}
    assert len(starts) == len(tr.runs) == 4


def _chain_mdp():
    """A 3-state, 2-action MDP that is not a grid: action 0 moves on, action 1 stays; reward on leaving 2."""
    from mac_core.model.mdp import TabularMDP

    P = np.zeros((3, 2, 3))
    for s in range(3):
        P[s, 0, (s + 1) % 3] = 0.9
        P[s, 0, s] = 0.1
        P[s, 1, s] = 1.0
    R = np.zeros((3, 2))
    R[2, 0] = 1.0
    return TabularMDP(P, R, [1.0, 0.0, 0.0], name="ring")


def test_a_custom_mdp_is_saved_and_a_resumed_run_is_bit_for_bit():
    cfg = SMALL.replace(budget=6_000, record_points=20, tau_points=2)
    mdp = _chain_mdp()
    a = Trainer(cfg, mdp=mdp)
    a.advance(cfg.budget)
    b = Trainer(cfg, mdp=mdp)
    b.advance(2_345)
    c = Trainer.from_json(b.to_json())
    assert c.mdp.name == "ring" and c.mdp.n_states == 3 and c.mdp.n_actions == 2
    np.testing.assert_array_equal(c.mdp.P, mdp.P)
    np.testing.assert_array_equal(c.mdp.R, mdp.R)
    c.advance(cfg.budget)
    _assert_same(a, c)


def test_big_grids_train_without_building_the_dense_transition_array():
    """60×60 (3,600 states): P[S, A, S'] would be 518 MB; the trainer and its records never build it, and
    τ_mix (dense matrix powers) is recorded as not computed."""
    from mac_core.model.grid import empty_grid

    cfg = TrainConfig(map=empty_grid(60), method="mac", seeds=(0,), budget=4_000, record_points=20, features="coords")
    tr = Trainer(cfg)
    tr.advance(cfg.budget)
    assert tr.mdp._P is None
    t = tr.table()
    assert len(t["J"]) == 21 and np.all(np.isfinite(t["J"])) and np.all(np.isfinite(t["grad_norm"]))
    assert np.all(np.isnan(t["tau_mix"])) and not tr.runs[0].stop_reason


def test_waiting_workers_sleep_until_their_turn_and_a_turn_wakes_one(monkeypatch):
    """Twenty Workers wait for one held slot: each waits once and is not woken until the turn is handed to it
    (no polling: thirty waiting trainings must cost the server nothing); give_back wakes the oldest alone; a
    waiter whose stop is asked leaves at once and the slot passes it by."""
    import threading
    import time

    from mac_core.serving import slots as slots_module

    waits = [0]

    class Counting(threading.Condition):
        def wait(self, timeout=None):
            waits[0] += self._lock is slots._lock  # the slots' waits only (Events wait on Conditions too)
            return super().wait(timeout)

    monkeypatch.setattr(slots_module.threading, "Condition", Counting)
    slots = TrainingSlots(1)
    assert slots.take(threading.Event())  # the slot is held
    stops = [threading.Event() for _ in range(20)]
    got = []
    threads = [threading.Thread(target=lambda e=e: got.append((e, slots.take(e)))) for e in stops]
    for t in threads:
        t.start()
        time.sleep(0.01)  # queue in order
    time.sleep(0.5)
    assert waits[0] == 20 and got == [], "a waiting Worker woke without its turn"
    stops[0].set()  # the oldest is asked to stop: it leaves, the slot will skip it
    slots.wake(stops[0])
    threads[0].join(2)
    assert got == [(stops[0], False)]
    slots.give_back()
    threads[1].join(2)
    assert got[1] == (stops[1], True) and len(got) == 2, "give_back must hand the turn to the oldest waiter alone"
    time.sleep(0.2)
    assert waits[0] == 20, "give_back woke more than the one it handed the turn to"
    for e in stops[2:]:
        e.set()
        slots.wake(e)
    for t in threads:
        t.join(2)
    assert [ok for _, ok in got[2:]] == [False] * 18


def test_turns_shorten_so_every_training_moves_within_a_second():
    slots, users = TrainingSlots(1), [object() for _ in range(530)]
    for u in users[:30]:
        slots.join(u)
    assert slots.trainings == 30
    assert slots.turn_seconds(0.2) == pytest.approx(1 / 30)  # 30 turns of 1/30 s: each training moves every second
    assert TrainingSlots(2).turn_seconds(0.2) == 0.2  # alone: full turns
    many = TrainingSlots(1)
    for u in users[30:]:
        many.join(u)
    assert many.turn_seconds(0.2) == 0.02  # never under 20 ms
