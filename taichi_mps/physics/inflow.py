"""An emitter's inflow speed over time: a constant, or a table of [time, speed] pairs.

A table is interpolated linearly between its rows and held at its first and last speeds outside them;
times are simulation times (not counted from the emitter's start). These helpers are plain Python (no
Taichi), shared by the emitters, the capacity estimate of `taichi-mps check` and the default sound
speed. The loader (scene/load.py) guarantees a table has increasing times and speeds >= 0.
"""
import bisect


def speed_at(speed, t):
    """The inflow speed [m/s] at time t."""
    if not isinstance(speed, list):
        return float(speed)
    times = [row[0] for row in speed]
    if t <= times[0]:
        return float(speed[0][1])
    if t >= times[-1]:
        return float(speed[-1][1])
    k = bisect.bisect_right(times, t)              # times[k - 1] <= t < times[k]
    (ta, ua), (tb, ub) = speed[k - 1], speed[k]
    return ua + (ub - ua) * (t - ta) / (tb - ta)


def distance(speed, t0, t1):
    """How far the inflow advances over [t0, t1]: the integral of the speed (exact, the speed being
    piecewise linear); 0 when t1 <= t0."""
    if t1 <= t0:
        return 0.0
    if not isinstance(speed, list):
        return float(speed) * (t1 - t0)
    knots = [t0] + [row[0] for row in speed if t0 < row[0] < t1] + [t1]
    return sum(0.5 * (speed_at(speed, a) + speed_at(speed, b)) * (b - a) for a, b in zip(knots, knots[1:]))


def peak(speed):
    """The largest inflow speed [m/s]."""
    return max(float(row[1]) for row in speed) if isinstance(speed, list) else float(speed)
