"""The flight stack between two MPC solves, as pure functions of floats: one source, two runs.

``MultirotorVehicle.advance`` (``swarmnet.core.flight``) runs :func:`fly_steps` as plain
Python, which is what every UAV process flies. ``swarm sim`` runs the same functions compiled
by numba (``swarmnet.sim.compiled``): the compiler is given this very source, so both
executions perform the same IEEE floating-point operations in the same order and give the
same bits (``tests/property/test_flight_kernel.py`` compares them on every world's
multirotor start states and on random states; the lockstep == sim tests compare whole runs).
``Multirotor.step``, ``GeometricController.update`` and ``MpcTracker.propagate`` call these
functions too, so there is no second copy of the arithmetic anywhere.

Written for both executions at once: no objects or attribute look-ups (numba compiles
functions of numbers, tuples and arrays), ``min``/``max`` spelled as the comparisons Python's
builtins make (their NaN and signed-zero choices, by construction), and no operation numba
would round differently: ``x ** 2`` is libm's ``pow`` in Python but ``x * x`` once numba sees
the constant 2 (they differ in ~1 in 1200 arguments), so the exponent arrives as an argument
(``ControlParams``'s ``2.0`` in :func:`control`'s constants), which keeps ``pow`` in both.
The gusts' random draws are made by the caller beforehand (``random.gauss``, in the order the
steps would draw them) and passed in.

Layouts (tuples of floats): body ``(px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, m0,
m1, m2, m3)``; reference ``(p, v, a)`` of x, then y, then z; the constants of
:func:`rotor_constants`, :func:`control_constants` and :func:`plan_constants`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Floats = tuple[float, ...]


def forcing(m0: float, m1: float, m2: float, m3: float, kb: Floats) -> Floats:
    """(f, 2 f, angular accelerations from the torques) for motor speeds m: the collective
    thrust per unit mass and the body torques divided by the inertia."""
    k, inv_m, arm, yaw, jx, jy, jz = kb[11], kb[4], kb[12], kb[13], kb[14], kb[15], kb[16]
    t0, t1, t2, t3 = k * m0 * m0, k * m1 * m1, k * m2 * m2, k * m3 * m3
    f = (t0 + t1 + t2 + t3) * inv_m
    return (
        f,
        f * 2.0,
        arm * (-t0 + t1 + t2 - t3) / jx,
        arm * (-t0 + t1 - t2 + t3) / jy,
        yaw * (-t0 - t1 + t2 + t3) / jz,
    )


def deriv(
    vx: float, vy: float, vz: float, qw: float, qx: float, qy: float, qz: float,
    wx: float, wy: float, wz: float, wr: Floats, wind: Floats, kb: Floats,
) -> Floats:  # fmt: skip
    """Time derivative of (velocity, quaternion, body rates) under the forcing ``wr``."""
    f, f2, tx, ty, tz = wr
    cxy, cz, g, ax_, ay_, az_ = kb[5], kb[6], kb[7], kb[8], kb[9], kb[10]
    rx, ry, rz = vx - wind[0], vy - wind[1], vz - wind[2]
    speed = math.sqrt(rx * rx + ry * ry + rz * rz)
    drag = cxy * speed
    return (
        f2 * (qx * qz + qw * qy) - drag * rx,
        f2 * (qy * qz - qw * qx) - drag * ry,
        f * (1.0 - 2.0 * (qx * qx + qy * qy)) - cz * speed * rz - g,
        -0.5 * (qx * wx + qy * wy + qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy + qz * wx - qx * wz),
        0.5 * (qw * wz + qx * wy - qy * wx),
        tx + ax_ * wy * wz,
        ty + ay_ * wz * wx,
        tz + az_ * wx * wy,
    )


def rotor_step(body: Floats, commands: Floats, wind: Floats, kb: Floats) -> Floats:
    """The body after one RK4 step of ``kb``'s dt with motor speed ``commands`` (saturated
    here) in the ``wind``; the motor lag is integrated exactly."""
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, s0, s1, s2, s3 = body
    lo, hi, lh, lf = kb[0], kb[1], kb[2], kb[3]
    dt, h2, h6 = kb[17], kb[18], kb[19]
    c0, c1, c2, c3 = commands
    # min(max(c, lo), hi) as Python's min and max decide it (lo < hi), without the calls.
    c0 = lo if lo > c0 else (hi if hi < c0 else c0)
    c1 = lo if lo > c1 else (hi if hi < c1 else c1)
    c2 = lo if lo > c2 else (hi if hi < c2 else c2)
    c3 = lo if lo > c3 else (hi if hi < c3 else c3)
    w0 = forcing(s0, s1, s2, s3, kb)
    wh = forcing(c0 + (s0 - c0) * lh, c1 + (s1 - c1) * lh, c2 + (s2 - c2) * lh,
                 c3 + (s3 - c3) * lh, kb)  # fmt: skip
    e0, e1, e2, e3 = (
        c0 + (s0 - c0) * lf,
        c1 + (s1 - c1) * lf,
        c2 + (s2 - c2) * lf,
        c3 + (s3 - c3) * lf,
    )
    w1 = forcing(e0, e1, e2, e3, kb)
    # Unrolled RK4: generator expressions over the 10 states cost ~40% more per step.
    a1, b1, c1_, d1, e1_, f1, g1, i1, j1, l1 = deriv(
        vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, w0, wind, kb
    )
    a2, b2, c2_, d2, e2_, f2, g2, i2, j2, l2 = deriv(
        vx + h2 * a1, vy + h2 * b1, vz + h2 * c1_, qw + h2 * d1, qx + h2 * e1_,
        qy + h2 * f1, qz + h2 * g1, wx + h2 * i1, wy + h2 * j1, wz + h2 * l1, wh, wind, kb,
    )  # fmt: skip
    a3, b3, c3_, d3, e3_, f3, g3, i3, j3, l3 = deriv(
        vx + h2 * a2, vy + h2 * b2, vz + h2 * c2_, qw + h2 * d2, qx + h2 * e2_,
        qy + h2 * f2, qz + h2 * g2, wx + h2 * i2, wy + h2 * j2, wz + h2 * l2, wh, wind, kb,
    )  # fmt: skip
    a4, b4, c4_, d4, e4_, f4, g4, i4, j4, l4 = deriv(
        vx + dt * a3, vy + dt * b3, vz + dt * c3_, qw + dt * d3, qx + dt * e3_,
        qy + dt * f3, qz + dt * g3, wx + dt * i3, wy + dt * j3, wz + dt * l3, w1, wind, kb,
    )  # fmt: skip
    qw += h6 * (d1 + 2.0 * (d2 + d3) + d4)
    qx += h6 * (e1_ + 2.0 * (e2_ + e3_) + e4_)
    qy += h6 * (f1 + 2.0 * (f2 + f3) + f4)
    qz += h6 * (g1 + 2.0 * (g2 + g3) + g4)
    n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    # Position integrates the stage velocities v, v+h/2 k1, v+h/2 k2, v+h k3.
    return (
        px + (dt * vx + h6 * dt * (a1 + a2 + a3)),
        py + (dt * vy + h6 * dt * (b1 + b2 + b3)),
        pz + (dt * vz + h6 * dt * (c1_ + c2_ + c3_)),
        vx + h6 * (a1 + 2.0 * (a2 + a3) + a4),
        vy + h6 * (b1 + 2.0 * (b2 + b3) + b4),
        vz + h6 * (c1_ + 2.0 * (c2_ + c3_) + c4_),
        qw * n, qx * n, qy * n, qz * n,
        wx + h6 * (i1 + 2.0 * (i2 + i3) + i4),
        wy + h6 * (j1 + 2.0 * (j2 + j3) + j4),
        wz + h6 * (l1 + 2.0 * (l2 + l3) + l4),
        e0, e1, e2, e3,
    )  # fmt: skip


def state_sum(body: Floats) -> float:
    """The sum of position, velocity, quaternion and rates: non-finite iff one of them is."""
    return (body[0] + body[1] + body[2] + body[3] + body[4] + body[5] + body[6] + body[7]
            + body[8] + body[9] + body[10] + body[11] + body[12])  # fmt: skip


def extremes(r0: float, r1: float, r2: float, r3: float) -> tuple[float, float]:
    """(max, min) of four floats as Python's builtins decide them (the first extreme is
    kept)."""
    hi = r0
    hi = r1 if r1 > hi else hi
    hi = r2 if r2 > hi else hi
    hi = r3 if r3 > hi else hi
    lo = r0
    lo = r1 if r1 < lo else lo
    lo = r2 if r2 < lo else lo
    lo = r3 if r3 < lo else lo
    return hi, lo


def mix(thrust: float, mx: float, my: float, mz: float, kc: Floats) -> Floats:
    """(Motor speeds (4), per-motor base thrust) for a wrench, desaturated: roll/pitch, then
    thrust, then yaw (``GeometricController.mix``)."""
    t_lo, t_hi, arm4, yaw4, inv_k = kc[20], kc[21], kc[22], kc[23], kc[24]
    # Inverse of the allocation in dynamics.Multirotor._wrench (same motor order).
    rx, ry, rz = mx / arm4, my / arm4, mz / yaw4
    r0, r1, r2, r3 = -rx - ry, rx + ry, rx - ry, -rx + ry
    hi, lo = extremes(r0, r1, r2, r3)
    spread = hi - lo
    if spread > t_hi - t_lo:
        k = (t_hi - t_lo) / spread
        r0, r1, r2, r3 = r0 * k, r1 * k, r2 * k, r3 * k
        hi, lo = extremes(r0, r1, r2, r3)
    # min(max(thrust / 4, t_lo - min(rp)), t_hi - max(rp)), as the builtins decide it.
    base = thrust / 4.0
    floor = t_lo - lo
    base = floor if floor > base else base
    ceiling = t_hi - hi
    base = ceiling if ceiling < base else base
    # Largest yaw share s in [0, 1] keeping every motor inside its band; yaw is -rz, -rz, rz, rz.
    s = 1.0
    for r, y in ((r0, -rz), (r1, -rz), (r2, rz), (r3, rz)):
        t = base + r
        if y > 0.0 and t + y > t_hi:
            x = (t_hi - t) / y
            s = x if x < s else s
        elif y < 0.0 and t + y < t_lo:
            x = (t_lo - t) / y
            s = x if x < s else s
    s = 0.0 if s < 0.0 else s  # max(s, 0.0) as the builtin decides it
    # max(t, t_lo) written as Python's max decides it (t unless t_lo > t).
    t0, t1 = base + r0 + s * -rz, base + r1 + s * -rz
    t2, t3 = base + r2 + s * rz, base + r3 + s * rz
    return (
        math.sqrt((t_lo if t_lo > t0 else t0) * inv_k),
        math.sqrt((t_lo if t_lo > t1 else t1) * inv_k),
        math.sqrt((t_lo if t_lo > t2 else t2) * inv_k),
        math.sqrt((t_lo if t_lo > t3 else t3) * inv_k),
        base,
    )


def control(
    body: Floats, ref: Floats, jerk: Floats, integral: Floats, dt: float, kc: Floats
) -> Floats:
    """(4 motor speed commands, new integral (3), collective thrust after saturation) of the
    SE(3) controller (``GeometricController.update``) tracking ``ref`` with ``jerk``."""
    px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = body[:13]
    (zone, ki_xy, ki_z, lim_xy, lim_z, lead, drag_ff, drag_xy, drag_z, m, g, kp_xy, kv_xy,
     kp_z, kv_z, fz_min, tan_tilt, cy, sy, two) = kc[:20]  # fmt: skip
    ex, ey, ez = px - ref[0], py - ref[3], pz - ref[6]
    evx, evy, evz = vx - ref[1], vy - ref[4], vz - ref[7]

    # Integral with clamping anti-windup: the state itself is bounded so that ki*I <= limit.
    ix, iy, iz = integral
    if ki_xy > 0.0:
        lim = lim_xy
        # min(max(x, -lim), lim) as Python's min and max decide it, without the calls.
        if abs(ex) < zone:
            ix += ex * dt
            ix = -lim if -lim > ix else (lim if lim < ix else ix)
        if abs(ey) < zone:
            iy += ey * dt
            iy = -lim if -lim > iy else (lim if lim < iy else iy)
    if ki_z > 0.0 and abs(ez) < zone:
        lim = lim_z
        iz += ez * dt
        iz = -lim if -lim > iz else (lim if lim < iz else iz)

    ffx, ffy, ffz = ref[2] + lead * jerk[0], ref[5] + lead * jerk[1], ref[8] + lead * jerk[2]
    if drag_ff != 0.0:
        rvx, rvy, rvz = ref[1], ref[4], ref[7]
        speed = math.sqrt(rvx**two + rvy**two + rvz**two)
        ffx += drag_xy * speed * rvx / m
        ffy += drag_xy * speed * rvy / m
        ffz += drag_z * speed * rvz / m
    fx = m * (ffx - kp_xy * ex - kv_xy * evx - ki_xy * ix)
    fy = m * (ffy - kp_xy * ey - kv_xy * evy - ki_xy * iy)
    fz = m * (ffz + g - kp_z * ez - kv_z * evz - ki_z * iz)

    # Tilt limit: keep the vertical component (altitude first), shorten the horizontal one.
    if fz_min > fz:  # fz = max(fz, fz_min)
        fz = fz_min
    fh = math.sqrt(fx * fx + fy * fy)
    fh_max = fz * tan_tilt
    if fh > fh_max:
        fx, fy = fx * fh_max / fh, fy * fh_max / fh
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    b3x, b3y, b3z = fx / fn, fy / fn, fz / fn

    # Desired frame: b3 from the force, b1 as close to the yaw heading (cy, sy) as b3 allows.
    b2x, b2y, b2z = b3y * 0.0 - b3z * sy, b3z * cy - b3x * 0.0, b3x * sy - b3y * cy
    n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x

    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation(qw, qx, qy, qz)
    thrust = fx * r02 + fy * r12 + fz * r22
    # E = Rd^T R; e_R = vee(E - E^T) / 2, E[i][j] = (column i of Rd) . (column j of R).
    e_21 = b3x * r01 + b3y * r11 + b3z * r21
    e_12 = b2x * r02 + b2y * r12 + b2z * r22
    e_02 = b1x * r02 + b1y * r12 + b1z * r22
    e_20 = b3x * r00 + b3y * r10 + b3z * r20
    e_10 = b2x * r00 + b2y * r10 + b2z * r20
    e_01 = b1x * r01 + b1y * r11 + b1z * r21
    erx, ery, erz = 0.5 * (e_21 - e_12), 0.5 * (e_02 - e_20), 0.5 * (e_10 - e_01)
    (nkr0, nkr1, nkr2, kw0, kw1, kw2, gx, gy, gz) = kc[25:34]
    mx = nkr0 * erx - kw0 * wx + gx * wy * wz
    my = nkr1 * ery - kw1 * wy + gy * wz * wx
    mz = nkr2 * erz - kw2 * wz + gz * wx * wy
    c0, c1, c2, c3, base = mix(thrust, mx, my, mz, kc)
    return c0, c1, c2, c3, ix, iy, iz, 4.0 * base


def rotation(w: float, x: float, y: float, z: float) -> Floats:
    """The rotation matrix (body -> world, row-major, 9 floats) of the unit quaternion."""
    return (
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
    )  # fmt: skip


def clipped_jerk(plan: Sequence[float], index: int, v: float, a: float, j_max: float) -> float:
    """The jerk of plan segment ``index``, past the plan's end the braking law
    ``v'' = -4 v' - 4 v``, clipped to ``j_max`` (``MpcTracker._jerk``)."""
    j = plan[index] if index < len(plan) else -4.0 * a - 4.0 * v
    # min(max(j, -j_max), j_max) as Python's min and max decide it.
    j = -j_max if -j_max > j else j
    return j_max if j_max < j else j


def propagate_axis(
    p: float, v: float, a: float, j: float, dt: float, dt2: float, dt3: float,
    v_max: float, a_max: float,
) -> Floats:  # fmt: skip
    """One axis's reference (p, v, a) after ``dt`` at constant jerk ``j`` (exact; ``dt2`` =
    dt²/2, ``dt3`` = dt³/6), velocity and acceleration clipped to the limits."""
    x = v + a * dt + j * dt2
    y = a + j * dt
    # min(max(x, -m), m) as Python's min and max decide it, without the calls.
    return (
        p + v * dt + a * dt2 + j * dt3,
        -v_max if -v_max > x else (v_max if v_max < x else x),
        -a_max if -a_max > y else (a_max if a_max < y else y),
    )


def fly_steps(
    n: int, body: Floats, gust: Floats, draws: Sequence[float], integral: Floats,
    ref: Floats, clock: Floats, plans: Sequence[Sequence[float]], kb: Floats, kc: Floats,
    km: Floats,
) -> tuple[int, Floats, Floats, Floats, float, Floats, Floats, Floats]:  # fmt: skip
    """``n`` physics steps of one UAV on the current MPC plans (no solve falls among them).

    Each step, as ``MultirotorVehicle.advance`` orders it: the clipped plan jerk, the SE(3)
    controller, one RK4 step in the wind (steady + gust; the gust then moves by the step's
    three ``draws``), the clock, the finiteness check and the reference propagation. Returns
    (steps done, body, gust, integral, collective thrust, reference, clock, the velocity
    before the last step); fewer steps than ``n`` are done when the state became non-finite
    (the last one done made it so). ``clock`` is (plan age, command age, body time) in
    seconds; ``thrust`` comes back NaN when ``n`` is 0.
    """
    step_s, dt, dt2, dt3, phi, kick = km[0], km[1], km[2], km[3], km[4], km[5]
    jmx, jmy, jmz, vmx, vmy, vmz, amx, amy, amz = km[6:15]
    sx, sy, sz = km[15], km[16], km[17]
    plan_age, command_age, time = clock
    gx, gy, gz = gust
    thrust = math.nan
    v_before = (body[3], body[4], body[5])
    done = 0
    for k in range(n):
        # The 1e-9 guards against 0.19999.. landing in the previous segment by rounding.
        index = int((plan_age + 1e-9) / step_s)
        jerk = (
            clipped_jerk(plans[0], index, ref[1], ref[2], jmx),
            clipped_jerk(plans[1], index, ref[4], ref[5], jmy),
            clipped_jerk(plans[2], index, ref[7], ref[8], jmz),
        )
        c0, c1, c2, c3, ix, iy, iz, thrust = control(body, ref, jerk, integral, dt, kc)
        integral = (ix, iy, iz)
        v_before = (body[3], body[4], body[5])
        body = rotor_step(body, (c0, c1, c2, c3), (sx + gx, sy + gy, sz + gz), kb)
        if kick > 0.0:
            gx = phi * gx + kick * draws[3 * k]
            gy = phi * gy + kick * draws[3 * k + 1]
            gz = phi * gz + kick * draws[3 * k + 2]
        time += dt
        done = k + 1
        if not math.isfinite(state_sum(body)):
            break
        plan_age += dt
        command_age += dt
        x = propagate_axis(ref[0], ref[1], ref[2], jerk[0], dt, dt2, dt3, vmx, amx)
        y = propagate_axis(ref[3], ref[4], ref[5], jerk[1], dt, dt2, dt3, vmy, amy)
        z = propagate_axis(ref[6], ref[7], ref[8], jerk[2], dt, dt2, dt3, vmz, amz)
        ref = (x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2])
    return (
        done,
        body,
        (gx, gy, gz),
        integral,
        thrust,
        ref,
        (plan_age, command_age, time),
        v_before,
    )
