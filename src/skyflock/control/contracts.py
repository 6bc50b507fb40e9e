"""Contracts of the control role: what a rate controller is.

A rate controller (``control.rate_controller``: a built-in name or ``"package.module:Name"``)
is an object with

``Params``
    a frozen dataclass: its parameters, each with a default; the scenario's ``[rate_params]``
    table sets them by name (units in the field comments, as every skyflock parameter).
``gains(params, vehicle, dt) -> G``
    the record the law reads at every step: a ``NamedTuple`` of floats, ints, bools and
    tuples of them (no arrays), from its parameters, the vehicle the controller knows
    (``dynamics.QuadrotorParams``: mass, model inertia, ...) and the physics step dt [s].
``initial(gains, rates) -> S``
    one vehicle's controller state when it turns at ``rates`` [rad/s]: a ``NamedTuple`` of
    floats and 3-tuples, everything the controller remembers (visible, nothing hidden).
``update(gains, state, rates, rate_ref, applied, has_applied) -> (S, torque)``
    one step of one vehicle at the physics rate, a pure function: ``rates`` the measured body
    rates p, q, r and ``rate_ref`` their reference from the attitude loop [rad/s, body
    frame]; ``applied`` the body torque [N m] the rotors really produced at the last step
    (after allocation and motor saturation; meaningful when ``has_applied``), for
    anti-windup; returns the new state and the body torque to ask for [N m] (3-tuples
    throughout, ``skyflock.vec3``). Numba-compilable (``skyflock.jit.njit``, or plain code
    Numba can compile): it is compiled into the simulation loop.

The built-in laws are written against it: ``control.l1.L1Law``, ``control.l1.BaselineLaw``,
``control.pid.PidLaw``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from ..dynamics.params import QuadrotorParams


@runtime_checkable
class RateLaw(Protocol):
    """A body-rate controller: rate reference -> torque, per vehicle (see the module)."""

    Params: type

    def gains(self, params: Any, vehicle: QuadrotorParams, dt: float) -> tuple: ...

    def initial(self, gains: Any, rates: tuple[float, float, float]) -> tuple: ...

    def update(self, gains: Any, state: Any, rates: Any, rate_ref: Any, applied: Any,
               has_applied: bool) -> tuple: ...


@runtime_checkable
class PositionLaw(Protocol):
    """The leader's position controller (``control.position_controller``): the desired
    acceleration for its reference, from which skyflock computes thrust and attitude.

    ``Params`` (frozen dataclass, the ``[position_params]`` table); ``gains(params, vehicle,
    cascade)`` (a NamedTuple; ``cascade``: the scenario's ``[control]`` gains and limits);
    ``accel(gains, x, pos_ref, vel_ref, acc_ref) -> Vec3``: x the leader's 12-number state,
    the reference position [m], velocity [m/s] and acceleration [m/s^2] as 3-tuples, world
    frame; returns the desired acceleration [m/s^2]. Stateless, compiled into the control
    loop (or plain Python Numba can compile). The failsafe's hold keeps the built-in PD.
    """

    Params: type

    def gains(self, params: Any, vehicle: QuadrotorParams, cascade: Any) -> tuple: ...

    def accel(self, gains: Any, x: Any, pos_ref: Any, vel_ref: Any, acc_ref: Any) -> tuple: ...
