"""What differs between the cyclonedds Python bindings skyflock runs on.

The PyPI wheel (11.x, no DDS Security) and the 0.10.x binding built from source
against a Cyclone DDS 0.10 library with security (``make secure-setup``) share
the API skyflock uses, except:

* 0.10 has no ``get_*_status()`` methods on readers and writers: the same
  C calls (``dds_get_publication_matched_status`` and friends) are made here
  through the binding's own library handle and status structures;
* 0.10.5's ``Entity.get_instance_handle()`` fails (``int()`` of a ctypes
  value): the handle is read through the same C call;
* the binding's C ``take`` is ``ddspy_take(reader, mask, n)`` in 11.x and
  ``ddspy_take(reader, n)`` (any state) in 0.10, and only 11.x types have
  ``deserialize_key``: :func:`take_serialized` and :func:`invalid_sample`;
* only a library built with DDS Security exports the ``DDS_Security_*``
  helpers, which is how :func:`has_security` tells.

Both set each taken sample's ``sample_info`` at run time, an attribute no message type
declares: :func:`info_of` and :func:`attach_info` read and set it, typed.

Every other function takes the binding's own entities and returns plain numbers.
"""

from __future__ import annotations

import ctypes as ct
from functools import cache
from typing import TYPE_CHECKING, Any, Protocol, cast

from cyclonedds.internal import dds_c_t, load_cyclonedds

if TYPE_CHECKING:
    from cyclonedds.internal import SampleInfo

_U64 = 1 << 64


@cache
def _lib() -> ct.CDLL:
    return load_cyclonedds()


def _status(entity: Any, name: str) -> Any:
    """The named status of a reader or writer: the method if the binding has it, else the C call."""
    method = getattr(entity, f"get_{name}_status", None)
    if method is not None:
        return method()
    st = getattr(dds_c_t, f"{name}_status")()
    _check(getattr(_lib(), f"dds_get_{name}_status")(ct.c_int32(entity._ref), ct.byref(st)),
           f"the {name} status", entity)
    return st


def _check(ret: int, what: str, entity: Any) -> None:
    if ret != 0:
        from cyclonedds.core import DDSException

        raise DDSException(ret, f"Occurred when getting {what} of {entity!r}")


def publication_matched(writer: Any) -> int:
    """How many readers this writer matches now."""
    return int(_status(writer, "publication_matched").current_count)


def subscription_matched(reader: Any) -> int:
    """How many writers this reader matches now."""
    return int(_status(reader, "subscription_matched").current_count)


def requested_incompatible_qos(reader: Any) -> tuple[int, int]:
    """(total count, last policy id) of writers this reader found incompatible."""
    st = _status(reader, "requested_incompatible_qos")
    return int(st.total_count), int(st.last_policy_id)


def offered_incompatible_qos(writer: Any) -> int:
    """How many readers this writer found incompatible."""
    return int(_status(writer, "offered_incompatible_qos").total_count)


def requested_deadline_missed(reader: Any) -> int:
    """How many deadlines this reader has missed."""
    return int(_status(reader, "requested_deadline_missed").total_count)


def instance_handle(entity: Any) -> int:
    """The entity's instance handle, unsigned, as samples' ``publication_handle`` carries it."""
    try:
        return entity.get_instance_handle() % _U64
    except (TypeError, ValueError):  # 0.10.5: int() of the ctypes value
        h = dds_c_t.instance_handle()
        _check(_lib().dds_get_instance_handle(ct.c_int32(entity._ref), ct.byref(h)),
               "the instance handle", entity)
        return h.value % _U64


@cache
def has_security() -> bool:
    """Is the loaded Cyclone DDS library built with DDS Security?"""
    return hasattr(_lib(), "DDS_Security_BinaryProperty_alloc")


def _is_11x() -> bool:
    """The 11.x binding generation: readers have status getters (and take has a mask)."""
    from cyclonedds.sub import DataReader

    return hasattr(DataReader, "get_subscription_matched_status")


_TAKE: Any = None  # set at the first take


def take_serialized(reader: Any, n: int) -> list:
    """Take up to ``n`` samples in any state: (serialized bytes, SampleInfo) pairs."""
    global _TAKE
    if _TAKE is None:
        _TAKE = _take_binding()
    ret = _TAKE(reader._ref, n)
    if isinstance(ret, int):
        from cyclonedds.core import DDSException

        raise DDSException(ret, f"Occurred while taking data in {reader!r}")
    return ret


def _take_binding() -> Any:
    """The binding's serialized take, with the 11.x or the 0.10 signature."""
    from cyclonedds._clayer import ddspy_take
    from cyclonedds.core import InstanceState, SampleState, ViewState

    if _is_11x():
        mask = SampleState.Any | ViewState.Any | InstanceState.Any
        return lambda ref, n: ddspy_take(ref, mask, n)
    return ddspy_take


class _Taken(Protocol):
    sample_info: SampleInfo


def info_of(sample: object) -> SampleInfo:
    """``sample.sample_info``: the SampleInfo the binding sets on every sample ``take()``
    returns (a message or an ``InvalidSample`` notice). The message types do not declare it
    (a declared field would be a field on the wire), so it is read here, typed."""
    return cast(_Taken, sample).sample_info


def attach_info(sample: object, info: SampleInfo) -> None:
    """Set ``sample.sample_info`` as the binding's own ``take()`` does (see :func:`info_of`)."""
    cast(_Taken, sample).sample_info = info


def invalid_sample(typ: Any, data: bytes, info: Any) -> Any:
    """A dispose/unregister notice as ``reader.take()`` returns it (key decoded if it can be)."""
    from cyclonedds.internal import InvalidSample

    key = typ.deserialize_key(data) if hasattr(typ, "deserialize_key") else data
    return InvalidSample(key, info)
