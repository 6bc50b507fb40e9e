"""The sample validator on its own: each rejection reason, ownership and rebinding."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import fast, raw_vehicle_states

from skyflock.comms.codec import VEHICLE_DTYPE, encode_vehicle_state
from skyflock.comms.messages import VehicleState
from skyflock.comms.validate import REASONS, SampleValidator, ValidationLimits

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing


def fields(s: VehicleState) -> tuple:
    return (s.vehicle_id, s.seq, s.stamp, s.position, s.velocity, s.acceleration, s.attitude,
            s.rates, s.role, s.mode)


def vs(i=1, seq=1, stamp=0.0, **kw) -> VehicleState:
    d = dict(vehicle_id=i, seq=seq, stamp=stamp, position=[0.0, 0.0, 5.0], velocity=[0.0] * 3,
             acceleration=[0.0] * 3, attitude=[0.0] * 3, rates=[0.0] * 3,
             role=0 if i == 0 else 1, mode=1)
    d.update(kw)
    return VehicleState(**d)


def test_good_sample_passes_and_counts_nothing() -> None:
    """A plausible sample is accepted and nothing is counted."""
    v = SampleValidator(4, own_id=2)
    assert v.check(vs(1), now=0.0, writer=11) is None
    assert not v.rejected


def test_each_reason() -> None:
    """Every kind of bad sample is rejected with its own reason."""
    v = SampleValidator(4, own_id=2, limits=ValidationLimits(position_bound=100.0))
    cases = {
        "non_finite": vs(1, rates=[0.0, float("inf"), 0.0]),
        "position_out_of_bounds": vs(1, position=[0.0, -101.0, 0.0]),
        "speed_out_of_bounds": vs(1, velocity=[80.0, 80.0, 0.0]),
        "stamp_in_future": vs(1, stamp=10.0),
        "unknown_vehicle": vs(7),
        "false_leader": vs(3, role=0),
        "impostor": vs(2),
        "bad_role_or_mode": vs(1, role=5),
    }
    for reason, sample in cases.items():
        assert v.check(sample, now=0.0) == reason
    assert v.check(vs(1, seq=5), now=0.0) is None
    assert v.check(vs(1, seq=5), now=0.0) == "sequence_backwards"
    assert v.check(vs(1, seq=4), now=0.0) == "sequence_backwards"
    assert set(v.rejected) == set(REASONS) and sum(v.rejected.values()) == len(REASONS) + 1


def test_id_belongs_to_first_writer_until_it_goes_silent() -> None:
    """Another writer under an owned id is an impostor until the owner is silent rebind_after."""
    v = SampleValidator(4, own_id=3, limits=ValidationLimits(rebind_after=1.0))
    assert v.check(vs(1, seq=10), now=0.0, writer=100) is None
    assert v.check(vs(1, seq=11), now=0.5, writer=200) == "impostor"
    assert v.check(vs(1, seq=12), now=0.6, writer=100) is None
    # the owner restarts as a new writer with its sequence starting over
    assert v.check(vs(1, seq=1), now=1.7, writer=300) is None
    assert v.check(vs(1, seq=13), now=1.8, writer=100) == "impostor"


@fast(300)
@given(raw_vehicle_states())
def test_anything_is_accepted_or_rejected_with_a_known_reason(sample) -> None:
    """Random field values never raise; they are accepted or rejected for a listed reason."""
    v = SampleValidator(4, own_id=1)
    r = v.check(sample, now=0.0, writer=5)
    assert r is None or r in REASONS


def _plausible() -> st.SearchStrategy:
    """Samples from a few ids and writers with repeats, steps back and edge values."""
    small = st.floats(-2e4, 2e4, allow_nan=False) | st.sampled_from([float("nan"), float("inf")])
    vec = st.lists(small, min_size=3, max_size=3)
    return st.builds(
        vs, st.integers(-1, 5), st.integers(0, 6), st.floats(-1.0, 3.0), position=vec,
        velocity=st.lists(st.floats(-90.0, 90.0), min_size=3, max_size=3), role=st.integers(-1, 2),
        mode=st.integers(-1, 4),
    )


@fast(200)
@given(st.lists(st.lists(st.tuples(_plausible() | raw_vehicle_states(), st.integers(1, 3)),
                         max_size=8), min_size=1, max_size=4),
       st.lists(st.floats(0.0, 1.5), min_size=4, max_size=4))
def test_batch_check_equals_sample_by_sample(batches, steps) -> None:
    """check_batch gives every row the reason check gives it, with the same bookkeeping."""
    one = SampleValidator(5, own_id=2, leaders=frozenset({0, 3}),
                          limits=ValidationLimits(position_bound=1e4))
    many = SampleValidator(5, own_id=2, leaders=frozenset({0, 3}),
                           limits=ValidationLimits(position_bound=1e4))
    now = 0.0
    for batch, dt in zip(batches, steps, strict=False):  # 1 to 4 batches, 4 steps
        now += dt
        data = b"".join(encode_vehicle_state(*fields(s)) for s, _ in batch)
        rows = np.frombuffer(data, VEHICLE_DTYPE)
        writers = [w for _, w in batch]
        expected = [one.check(s, now, w) for s, w in batch]
        assert many.check_batch(rows, now, writers).tolist() == [r is None for r in expected]
        assert many.rejected == one.rejected
        assert many.last_seq == one.last_seq and many.owner == one.owner


@fast(200)
@given(st.lists(st.lists(st.tuples(_plausible() | raw_vehicle_states(), st.integers(1, 3)),
                         max_size=8), min_size=1, max_size=4),
       st.lists(st.floats(0.0, 1.5), min_size=4, max_size=4))
def test_a_take_checked_and_kept_in_one_call_equals_the_two_steps(batches, steps) -> None:
    """check_and_keep on C rows (the agents' take) gives the codes, the counts, the validator's
    and the link table's state and the known states of check_batch then record_and_keep."""
    from skyflock.comms.batch_kernels import CHECKS
    from skyflock.comms.cvehicle import VEHICLE_C_DTYPE
    from skyflock.comms.links import LinkTable

    def side():
        return (SampleValidator(5, own_id=2, leaders=frozenset({0, 3})), LinkTable(5, 0.5),
                np.full((5, 9), np.nan), np.full(5, -np.inf))

    (v1, l1, k1, s1), (v2, l2, k2, s2) = side(), side()
    now = 0.0
    for batch, dt in zip(batches, steps, strict=False):
        now += dt
        data = b"".join(encode_vehicle_state(*fields(s)) for s, _ in batch)
        wire = np.frombuffer(data, VEHICLE_DTYPE)
        rows = np.zeros(len(batch), VEHICLE_C_DTYPE)
        for name in VEHICLE_C_DTYPE.names:
            if name:
                rows[name] = wire[name]
        writers = np.array([w for _, w in batch], np.uint64)
        ok = v1.check_batch(wire, now, writers)
        l1.record_and_keep(ok, wire, 0.5, now, k1, s1)
        codes = v2.check_and_keep(rows, writers, now, l2, 0.5, k2, s2)
        assert (codes == 0).tolist() == ok.tolist()
        assert all(c == 0 or CHECKS[c - 1] in v2.rejected for c in codes.tolist())
        assert v2.rejected == v1.rejected
        assert v2.last_seq == v1.last_seq and v2.owner == v1.owner
        for a, b in zip(l1.kernel_state(), l2.kernel_state(), strict=True):
            assert np.array_equal(a, b, equal_nan=True)
        assert np.array_equal(k1, k2, equal_nan=True) and np.array_equal(s1, s2)
