"""Automatic extraction of one representative cycle of a periodic clip (the thesis cut by hand).

1. Normalise each joint over the clip (still joints drop out), so every joint counts alike.
2. Period: the summed autocorrelation of the normalised joints (computed by FFT) is searched
   for its first strong peak — the first local maximum within ``peak_share`` of the highest peak
   in [min_period, max_period] — refined to a fraction of a frame by a parabola through the peak.
   Taking the first strong peak, not the highest, avoids reading two periods as one.
3. Where: D(t) = ‖q(t) − q(t + P)‖² measures how much the motion differs one period later; its
   running mean over one period, divided by how much the joints move in that window, is lowest
   where the motion is most steadily periodic (the start-up from standing and the stop are
   avoided; windows that hardly move — standing still — are never chosen). There the period
   is refined to the lag that minimises that mean (the autocorrelation is biased by the
   unsteady parts), and the cycle [start, start + P) is cut.
4. The clip is cut into every whole, moving cycle that shares that phase; ``Cycle.q`` is either
   the chosen cycle ("best") or the mean of all whole cycles resampled to the same length
   ("average").
A manual ``frame_range`` overrides steps 2–4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eigenpose.arrays import frames_matrix, standardise
from eigenpose.exceptions import CycleNotFoundError
from hoap2_description.trajectory import JointTrajectory

MIN_CYCLES = 2.0
MIN_MOTION_SHARE = 0.1
"""A window one period long whose summed joint variance is below this share of the clip's is
standing still, not a cycle (a still stretch repeats itself perfectly)."""


@dataclass(frozen=True)
class Cycle:
    """One representative cycle of a clip.

    start, stop: frame range [start, stop) of the chosen cycle; frame ``stop`` starts the next.
    rate: frames per second, Hz.
    period_frames: estimated period in frames (fractional); equals stop − start when manual.
    bounds: (K, 2) [start, stop) of every whole cycle cut at the chosen phase, frames.
    q: (L, m) the representative cycle's joint angles, rad (L = stop − start).
    method: "best", "average" or "manual".
    joint_names: names of the columns of ``q`` when the clip was a ``JointTrajectory``, else ().
    """

    start: int
    stop: int
    rate: float
    period_frames: float
    bounds: np.ndarray
    q: np.ndarray
    method: str
    joint_names: tuple[str, ...] = ()

    @property
    def period(self) -> float:
        """Period, s."""
        return self.period_frames / self.rate

    def to_trajectory(self) -> JointTrajectory:
        """The representative cycle as a ``JointTrajectory`` (needs ``joint_names``)."""
        if not self.joint_names:
            raise CycleNotFoundError("the cycle came from an array: it has no joint names")
        return JointTrajectory(self.joint_names, self.rate, self.q,
                               metadata={"cycle": [self.start, self.stop], "method": self.method})

    def __iter__(self):
        # Lets callers write ``start, stop = extract_cycle(...)``.
        return iter((self.start, self.stop))


def extract_cycle(data, rate: float | None = None, frame_range: tuple[int, int] | None = None,
                  method: str = "best", min_period: float = 0.3, max_period: float = 3.0,
                  peak_share: float = 0.8) -> Cycle:
    """One representative cycle of a ``JointTrajectory`` or (T, m) array of joint angles, rad.

    rate: Hz (taken from the trajectory when omitted). min_period, max_period: the period search
    range, s. frame_range: [start, stop) chosen by hand; skips the search.
    """
    names: tuple[str, ...] = ()
    if isinstance(data, JointTrajectory):
        rate = data.rate if rate is None else rate
        names, data = tuple(data.joint_names), data.q
    if rate is None or not np.isfinite(rate) or rate <= 0:
        raise CycleNotFoundError(f"rate is {rate}, expected a positive number of Hz")
    theta = frames_matrix(data, "joint angles", min_rows=2)
    if frame_range is not None:
        start, stop = (int(v) for v in frame_range)
        if not 0 <= start < stop - 1 < len(theta):
            raise CycleNotFoundError(
                f"frame_range {frame_range} is not inside the clip's {len(theta)} frames")
        return Cycle(start, stop, float(rate), float(stop - start),
                     np.array([[start, stop]]), theta[start:stop].copy(), "manual", names)
    if method not in ("best", "average"):
        raise CycleNotFoundError(f"method is '{method}', expected 'best' or 'average'")

    q, _, _, moving = standardise(theta)
    if not moving.any():
        raise CycleNotFoundError("no joint moves in the clip, so it has no cycle")
    period = _period_frames(q, rate, min_period, max_period, peak_share)
    start = _steadiest_start(q, round(period))
    period = _refined_period(q, start, period)
    lag = round(period)
    start = _steadiest_start(q, lag)
    stop = start + lag

    first = start - int(np.floor(start / period)) * period
    starts = np.arange(first, len(theta) - period + 1e-9, period)
    bounds = np.column_stack([np.round(starts), np.round(starts + period)]).astype(int)
    whole = bounds[:, 1] <= len(theta)
    bounds, starts = bounds[whole], starts[whole]
    moving = _moving_windows(q, lag)[1][np.minimum(bounds[:, 0], len(q) - lag)]
    bounds, starts = bounds[moving], starts[moving]
    if method == "best":
        cycle_q = theta[start:stop].copy()
    else:
        phase = np.arange(lag) / lag
        cycle_q = np.mean([_resample(theta, s, period, phase) for s in starts], axis=0)
    return Cycle(start, stop, float(rate), float(period), bounds, cycle_q, method, names)


def _period_frames(q: np.ndarray, rate: float, min_period: float, max_period: float,
                   peak_share: float) -> float:
    frames = len(q)
    lo = max(2, int(np.floor(min_period * rate)))
    hi = min(int(np.ceil(max_period * rate)), int(frames / MIN_CYCLES))
    if hi <= lo + 1:
        raise CycleNotFoundError(
            f"clip of {frames} frames at {rate} Hz is too short to hold {MIN_CYCLES:g} cycles "
            f"of at least {min_period} s")
    size = 1 << int(np.ceil(np.log2(2 * frames)))
    spectrum = np.fft.rfft(q, n=size, axis=0)
    acf = np.fft.irfft(np.sum(np.abs(spectrum) ** 2, axis=1), n=size)[:frames]
    acf /= acf[0]
    window = acf[lo - 1: hi + 2]
    peaks = np.flatnonzero((window[1:-1] >= window[:-2]) & (window[1:-1] > window[2:])) + 1
    if len(peaks) == 0 or window[peaks].max() <= 0:
        raise CycleNotFoundError(
            f"no periodic motion between {min_period} s and {max_period} s in the clip")
    strong = peaks[window[peaks] >= peak_share * window[peaks].max()]
    k = strong[0]
    left, centre, right = window[k - 1], window[k], window[k + 1]
    curvature = left - 2 * centre + right
    offset = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
    return float(lo - 1 + k + offset)


def _moving_windows(q: np.ndarray, lag: int) -> tuple[np.ndarray, np.ndarray]:
    """(T − lag + 1,) summed joint variance of each window [t, t + lag), and whether it moves
    (``MIN_MOTION_SHARE``)."""
    motion = _window_variance(q, lag)
    return motion, motion >= MIN_MOTION_SHARE * np.sum(np.var(q, axis=0))


def _steadiest_start(q: np.ndarray, lag: int) -> int:
    """Start of the window of ``lag`` frames where q(t) and q(t + lag) differ least relative to
    how much the motion moves within the window (step 3), among windows that move."""
    mismatch = np.sum((q[lag:] - q[:-lag]) ** 2, axis=1)
    repeat = np.convolve(mismatch, np.ones(lag) / lag, mode="valid")
    motion, moving = (part[: len(repeat)] for part in _moving_windows(q, lag))
    if not moving.any():
        raise CycleNotFoundError("no stretch of the clip one period long moves enough to be a "
                                 "cycle")
    score = np.where(moving, repeat / np.where(moving, motion, 1.0), np.inf)
    return int(np.argmin(score))


def _window_variance(q: np.ndarray, lag: int) -> np.ndarray:
    """(T − lag + 1,) summed per-joint variance of q over each window [t, t + lag)."""
    zero = np.zeros((1, q.shape[1]))
    sums = np.vstack([zero, np.cumsum(q, axis=0)])
    squares = np.vstack([zero, np.cumsum(q**2, axis=0)])
    window_sum = sums[lag:] - sums[:-lag]
    window_squares = squares[lag:] - squares[:-lag]
    return np.sum(window_squares / lag - (window_sum / lag) ** 2, axis=1)


def _refined_period(q: np.ndarray, start: int, period: float, spread: float = 0.15) -> float:
    """The period that best maps the cycle at ``start`` onto the next one (step 3's measure,
    minimised over lags within ``spread`` of ``period``, parabola through the minimum). The
    autocorrelation's peak is biased by start-up and stopping; this uses the steady part only."""
    window = round(period)
    lags = np.arange(max(2, int(period * (1 - spread))), int(period * (1 + spread)) + 1)
    lags = lags[start + window + lags <= len(q)]
    if len(lags) < 3:
        return period
    base = q[start:start + window]
    cost = np.array([np.mean(np.sum((q[start + lag:start + lag + window] - base) ** 2, axis=1))
                     for lag in lags])
    k = int(np.argmin(cost))
    if not 0 < k < len(lags) - 1:
        return float(lags[k])
    curvature = cost[k - 1] - 2 * cost[k] + cost[k + 1]
    return float(lags[k] + (0.5 * (cost[k - 1] - cost[k + 1]) / curvature if curvature > 0 else 0))


def _resample(theta: np.ndarray, start: float, period: float, phase: np.ndarray) -> np.ndarray:
    """(len(phase), m) joint angles at frames start + phase·period, linearly interpolated."""
    position = start + phase * period
    below = np.clip(np.floor(position).astype(int), 0, len(theta) - 2)
    weight = (position - below)[:, None]
    return (1 - weight) * theta[below] + weight * theta[below + 1]
