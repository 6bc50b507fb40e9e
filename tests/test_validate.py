"""The sample validator on its own: each rejection reason, ownership and rebinding."""

from __future__ import annotations

from hypothesis import given

from skyflock.comms.messages import VehicleState
from skyflock.comms.validate import REASONS, SampleValidator, ValidationLimits
from strategies import fast, raw_vehicle_states


def vs(i=1, seq=1, stamp=0.0, **kw) -> VehicleState:
    d = dict(vehicle_id=i, seq=seq, stamp=stamp, position=[0.0, 0.0, 5.0], velocity=[0.0] * 3,
             acceleration=[0.0] * 3, attitude=[0.0] * 3, rates=[0.0] * 3, role=0 if i == 0 else 1, mode=1)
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
    """Another writer under an owned id is an impostor, until the owner is silent for rebind_after."""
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
