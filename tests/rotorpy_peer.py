"""RotorPy's Multirotor beside skyflock's eq. (1)-(7), for tests/test_presets.py, and the
figures of docs/realism.md's "Vehicle presets":

    python tests/rotorpy_peer.py

Both models get the same rotor speeds in the same state; skyflock's rotor i is RotorPy's
r_i for the Crazyflie (frame "x"), PX4's rotor_k of PX4_ORDER for the X500. Attitude rates
are compared as the rotation matrix's derivative: skyflock's from its Euler-angle rates (the
product rule on Rz Ry Rx), RotorPy's from its quaternion rate. Needs RotorPy (the test
extra).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from preset_steps import hover_speed, skyflock_derivative
from rotorpy.vehicles.crazyflie_params import quad_params as CF_PARAMS
from rotorpy.vehicles.multirotor import Multirotor, quat_dot
from scipy.spatial.transform import Rotation

from skyflock.dynamics.params import QuadrotorParams
from skyflock.dynamics.presets import CRAZYFLIE, PRESETS, X500
from skyflock.dynamics.quadrotor import derivative, euler_trig, mix, model, rk4_step

NO_AERO = {"drag_translational": 0.0, "drag_rotational": 0.0, "rotor_inertia": 0.0}
PX4_ORDER = (2, 0, 3, 1)  # skyflock rotor i (front-left, clockwise) is PX4 x500's rotor_k


def x500_rotorpy_params() -> dict:
    """RotorPy's parameter dict of the X500 as PX4's SDF places and spins its rotors
    (rotor_k in PX4's order; 'cw' turning gives +z reaction torque: RotorPy direction +1)."""
    p = dict(CF_PARAMS)
    xy = 0.174
    p.update(mass=X500.mass, Ixx=X500.inertia_x, Iyy=X500.inertia_y, Izz=X500.inertia_z,
             k_eta=X500.thrust_factor, k_m=X500.drag_factor, rotor_speed_max=1000.0,
             rotor_pos={"r0": np.array([xy, -xy, 0.0]), "r1": np.array([-xy, xy, 0.0]),
                        "r2": np.array([xy, xy, 0.0]), "r3": np.array([-xy, -xy, 0.0])},
             rotor_directions=np.array([-1, -1, 1, 1]))  # ccw, ccw, cw, cw
    return p


CASES = {  # preset -> (RotorPy params, RotorPy rotor index of skyflock's rotor i)
    "crazyflie": (CF_PARAMS, (0, 1, 2, 3)),
    "x500": (x500_rotorpy_params(), PX4_ORDER),
}


def rotorpy_state(x: np.ndarray, speeds: np.ndarray) -> dict:
    q = Rotation.from_euler("ZYX", x[[8, 7, 6]]).as_quat()  # R = Rz(psi) Ry(theta) Rx(phi)
    return {"x": x[0:3].copy(), "v": x[3:6].copy(), "q": q, "w": x[9:12].copy(),
            "wind": np.zeros(3), "rotor_speeds": speeds.copy()}


def hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rdot_from_euler(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """d/dt Rz(psi) Ry(theta) Rx(phi) by the product rule (R_a' = R_a [e_a]x a_dot)."""
    rz, ry, rx = (Rotation.from_euler(a, v).as_matrix() for a, v in
                  (("z", eta[2]), ("y", eta[1]), ("x", eta[0])))
    e = np.eye(3)
    return (rz @ hat(e[2]) @ ry @ rx * eta_dot[2] + rz @ ry @ hat(e[1]) @ rx * eta_dot[1]
            + rz @ ry @ rx @ hat(e[0]) * eta_dot[0])


def rdot_from_quat(q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """R [w]x with w the body rate of the quaternion rate ([x, y, z, w], scipy's order)."""
    qw, qv = q[3], q[:3]
    dw, dv = qdot[3], qdot[:3]
    w = 2.0 * (qw * dv - dw * qv - np.cross(qv, dv))  # vector part of 2 q* (x) qdot
    return Rotation.from_quat(q).as_matrix() @ hat(w)


def random_case(rng: np.random.Generator, p: QuadrotorParams) -> tuple[np.ndarray, np.ndarray]:
    x = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 3),
                        rng.uniform(-0.6, 0.6, 3) * (1.0, 1.0, 5.0), rng.uniform(-4, 4, 3)])
    hover = math.sqrt(p.hover_thrust / (4.0 * p.thrust_factor))
    return x, hover * rng.uniform(0.5, 1.3, 4)


def fly_skyflock(p: QuadrotorParams, x0: np.ndarray, speeds: np.ndarray, t: float,
                  dt: float) -> np.ndarray:
    m = model(p)
    f = p.thrust_factor * speeds**2
    torque, thrust, om = mix((f[0], f[1], f[2], f[3]), m)
    x, k1, work = x0.copy(), np.zeros(12), np.zeros((4, 12))
    inertia, calm = tuple(p.inertia), (0.0, 0.0, 0.0)
    for _ in range(round(t / dt)):
        derivative(x, thrust, torque, om, inertia, calm, m, k1)
        rk4_step(x, euler_trig(x), k1, thrust, torque, om, inertia, calm, m, dt, work)
    return x


def fly_rotorpy(vehicle: Multirotor, x0: np.ndarray, speeds: np.ndarray, t: float,
                 dt: float) -> dict:
    state = rotorpy_state(x0, speeds)
    for _ in range(round(t / dt)):
        state = vehicle.step(state, {"cmd_motor_speeds": speeds}, dt)
    return state


STEP = np.array([1.004, 1.0, 0.997, 1.0])  # rotor speeds / hover: a climb, roll and yaw step


def derivative_errors(name: str, frame: str | None = None, n: int = 20
                      ) -> tuple[float, float, float]:
    """Largest relative differences (v_dot, w_dot, R_dot; each over the largest component)
    between RotorPy (aero off) and the preset without its drag terms, over ``n`` seeded
    random states and rotor speeds (``frame`` replaces the preset's, to see it matter)."""
    params, order = CASES[name]
    p = dataclasses.replace(PRESETS[name], **NO_AERO)
    p = dataclasses.replace(p, frame=frame) if frame else p
    vehicle = Multirotor(params, aero=False)
    rng = np.random.default_rng(7)
    worst = [0.0, 0.0, 0.0]
    for _ in range(n):
        x, speeds = random_case(rng, p)
        rp_speeds = np.empty(4)
        rp_speeds[list(order)] = speeds
        state = rotorpy_state(x, rp_speeds)
        rp = vehicle.statedot(state, {"cmd_motor_speeds": rp_speeds}, 1e-3)
        ours = skyflock_derivative(p, x, speeds)
        rdot = rdot_from_quat(state["q"], quat_dot(state["q"], state["w"]))
        pairs = ((ours[3:6], rp["vdot"]), (ours[9:12], rp["wdot"]),
                 (rdot_from_euler(x[6:9], ours[6:9]), rdot))
        for i, (a, b) in enumerate(pairs):
            worst[i] = max(worst[i], float(np.abs(a - b).max() / np.abs(b).max()))
    return worst[0], worst[1], worst[2]


def step_differences(name: str = "crazyflie", step: np.ndarray = STEP, t: float = 0.5,
                     dt: float = 1e-3, **integrator: object
                     ) -> tuple[np.ndarray, dict, tuple[float, float, float, float]]:
    """The preset ``name`` (no drag) from hover at 1 m for ``t`` s of rotor speeds
    ``step`` x hover in both models: skyflock's end state, RotorPy's, and the largest
    differences (position [m], velocity [m/s], attitude [rad], body rates [rad/s])."""
    params, order = CASES[name]
    p = dataclasses.replace(PRESETS[name], **NO_AERO)
    x0 = np.zeros(12)
    x0[2] = 1.0
    speeds = hover_speed(p) * step
    rp_speeds = np.empty(4)
    rp_speeds[list(order)] = speeds
    ours = fly_skyflock(p, x0, speeds, t, dt)
    kw = {"integrator_kwargs": {"method": "RK45", **integrator}} if integrator else {}
    rp = fly_rotorpy(Multirotor(params, aero=False, **kw), x0, rp_speeds, t, dt)
    rel = Rotation.from_quat(rp["q"]).inv() * Rotation.from_euler("ZYX", ours[[8, 7, 6]])
    diffs = (float(np.abs(ours[0:3] - rp["x"]).max()), float(np.abs(ours[3:6] - rp["v"]).max()),
             float(rel.magnitude()), float(np.abs(ours[9:12] - rp["w"]).max()))
    return ours, rp, diffs


def main() -> None:
    for name in CASES:
        for frame in ("x", "plus"):
            e = derivative_errors(name, frame)
            print(f"{name:9s} frame {frame:4s}: largest relative difference v_dot {e[0]:.2e}, "
                  f"w_dot {e[1]:.2e}, R_dot {e[2]:.2e}")
    for label, kw in (("RK45 defaults", {}), ("RK45 rtol 1e-10", {"rtol": 1e-10,
                                                                  "atol": 1e-12})):
        for name in CASES:
            for what, step in (("hover", np.ones(4)), ("step", STEP)):
                ours, _, d = step_differences(name, step, **kw)
                print(f"{name:9s} {what:5s}, RotorPy {label}: moved "
                      f"{np.abs(ours[0:3] - [0, 0, 1]).max():.4f} m, roll {ours[6]:.4f} "
                      f"pitch {ours[7]:.4f} rad; differences: position {d[0]:.1e} m, velocity "
                      f"{d[1]:.1e} m/s, attitude {d[2]:.1e} rad, rates {d[3]:.1e} rad/s")
    p = CRAZYFLIE
    print(f"crazyflie hover {hover_speed(p):.2f} rad/s, k_t {p.drag_translational:.4e} N s/m, "
          f"vertical rotor drag / k_t {CF_PARAMS['k_z'] / CF_PARAMS['k_d']:.4f}")
    print(f"x500 hover {hover_speed(X500):.2f} rad/s, k_t {X500.drag_translational:.4e} N s/m")


if __name__ == "__main__":
    main()
