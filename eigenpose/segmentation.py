"""Automatic segmentation of a long motion into periodic patterns with CNLPCA (thesis §2.2–2.3).

Preprocessing (§2.3): each column is normalised to zero mean and unit variance (still columns
dropped), then reduced to 3-D features, by a Kramer NLPCA network as in the thesis (20-25-3-25-20)
or, faster and deterministic, by linear PCA (the eigenposes of the joined sequence).

1. Growth (Table 2.1): a fresh CNLPCA network gets the first ``initial_points`` points, then
   ``n`` more at a time in temporal order; after each addition it is trained again (warm-started)
   and the addition is kept while MSE_new < (1 + α)·max(MSE_old, floor). Otherwise the n points
   are rejected and start the next network. floor = mse_floor × (mean variance of the features
   per coordinate): it stops a network that fits its first points almost exactly from rejecting
   the next ones for a rise that is small in absolute terms.
2. Redundancy minimisation (Table 2.2): D_ij = 1/d_avg² for segments i < j; while the largest
   D_ij exceeds ``threshold`` the two patterns are merged and one network is trained again on
   all their points. ``threshold`` defaults to 1/(merge_distance·s)², s the RMS distance of the
   features from their mean. d_avg: ``merge_metric="points"`` (default) — the mean distance
   between one segment's points and the other network's output for them, the smaller of the
   two directions (the measure of the thesis's Fig 2.5); ``"curve"`` — the mean distance between
   network i's closed curve (θ swept over [0, 2π)) and network j's output for it (Table 2.2's
   wording). A network fitted to part of a loop extrapolates its closed curve arbitrarily where
   it saw no data, so the curve measure keeps fragments of one pattern apart.
3. Reallocation (§2.3: "their data points were reallocated"): every frame is given to the
   pattern network that reconstructs it best, with a cost of ``switch_frames`` typical per-frame
   errors for each change of pattern (a Viterbi pass over the frames); a pattern is dropped
   while doing without it raises the total cost by less than the factor (1 + α) of step 1;
   between passes (``rounds`` in all) each pattern gets a fresh network trained on its frames at
   least initial_points/2 from a change of pattern (a warm-started one keeps the lobe it grew to
   reach the other pattern's frames next to a change, and so keeps those frames). It moves the
   boundaries, which step 1 can only place at multiples of n from a segment's start, to where
   the patterns change, and removes the networks of segments whose first points straddled a
   change (they fit a mixture of two patterns). ``switch_frames=0`` skips it (the thesis's
   algorithm alone).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from eigenpose.arrays import frames_matrix, standardise
from eigenpose.exceptions import ConstantDataError, InsufficientDataError, ModelFileError
from eigenpose.nlpca import CNLPCA, NLPCA
from hoap2_description.fileio import load_archive, require, save_archive, software_versions

MERGE_METRICS = ("points", "curve")
KIND = "Segmentation"
NETWORK_PREFIX = "network_"


@dataclass(frozen=True)
class SegmentationParameters:
    """The thesis's free parameters (n, α, threshold) and ours.

    n: points added per step (Table 2.1). alpha: allowed relative MSE rise (0 < α < 1); also the
    allowed rise of the reallocation cost when a pattern is dropped. initial_points: points a new
    network starts from. mse_floor: share of the features' mean variance per coordinate below
    which MSE changes are ignored (see module doc). merge_distance: default threshold scale, in
    units of the features' RMS radius. threshold: D_ij above which two patterns merge (feature
    units⁻²); None = from merge_distance. merge_metric: "points" or "curve" (module doc).
    switch_frames: cost of a change of pattern in the reallocation, in typical per-frame squared
    errors; 0 = no reallocation. rounds: reallocation passes. reduce: "pca" or "nlpca" (20-D →
    3-D preprocessing). hidden: CNLPCA hidden nodes (thesis 3; its 3-3-2-3-3 network cannot
    follow irregular human loops, §2.4). nlpca_hidden: NLPCA encoding/decoding nodes (thesis 25).
    max_iter: BFGS iterations per training (enough to converge: an unconverged MSE fluctuates
    and triggers false splits). seed: initial weights of every network.
    """

    n: int = 10
    alpha: float = 0.2
    initial_points: int = 40
    mse_floor: float = 0.005
    merge_distance: float = 0.5
    threshold: float | None = None
    merge_metric: str = "points"
    switch_frames: float = 30.0
    rounds: int = 2
    reduce: str = "pca"
    hidden: int = 5
    nlpca_hidden: int = 25
    max_iter: int = 500
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n < 1 or self.initial_points < 3:
            raise InsufficientDataError("n must be ≥ 1 and initial_points ≥ 3")
        if not 0 < self.alpha < 1:
            raise InsufficientDataError(f"alpha is {self.alpha}, expected 0 < α < 1")
        if self.reduce not in ("pca", "nlpca"):
            raise InsufficientDataError(f"reduce is '{self.reduce}', expected 'pca' or 'nlpca'")
        if self.merge_metric not in MERGE_METRICS:
            raise InsufficientDataError(
                f"merge_metric is '{self.merge_metric}', expected one of {MERGE_METRICS}")
        if self.switch_frames < 0 or self.rounds < 0:
            raise InsufficientDataError("switch_frames and rounds must be ≥ 0")


@dataclass(frozen=True)
class Segment:
    """Frames [start, stop) assigned to one network; pattern: index into ``networks``."""

    start: int
    stop: int
    pattern: int


@dataclass
class Segmentation:
    """features: (T, 3) reduced data. segments: the result in temporal order — maximal runs of
    frames with one pattern after merging and reallocation. raw_segments: Table 2.1's segments
    (before merging; each its own pattern). networks: one CNLPCA per pattern. redundancy:
    (S, S) D_ij of the raw segments (i < j; 0 elsewhere), feature units⁻². threshold: the D
    used."""

    features: np.ndarray
    segments: list[Segment]
    raw_segments: list[Segment]
    networks: list[CNLPCA]
    redundancy: np.ndarray
    threshold: float
    parameters: dict[str, Any] = field(default_factory=dict)

    @property
    def boundaries(self) -> list[int]:
        """Frames where the pattern changes (starts of ``segments`` after the first)."""
        return [s.start for s in self.segments[1:]]

    @property
    def pattern_count(self) -> int:
        return len(self.networks)

    def save(self, path: str | os.PathLike) -> Path:
        """Write a ``Segmentation`` archive (hoap2_description.fileio format), the pattern
        networks included (``network_<k>_`` + ``NLPCA.arrays`` names)."""
        arrays = {"features": self.features, "segments": _segment_table(self.segments),
                  "raw_segments": _segment_table(self.raw_segments),
                  "redundancy": self.redundancy}
        for k, network in enumerate(self.networks):
            arrays |= {f"{NETWORK_PREFIX}{k}_{name}": value
                       for name, value in network.arrays().items()}
        return save_archive(path, KIND, arrays,
                            {"threshold": self.threshold, "patterns": len(self.networks),
                             "parameters": self.parameters, "software": software_versions()})

    @classmethod
    def load(cls, path: str | os.PathLike) -> Segmentation:
        """Read a ``save``d archive. A file of another kind or without a field raises
        ``FileFormatError``, inconsistent fields ``ModelFileError``; both name the file and the
        field."""
        arrays, metadata = load_archive(path, KIND)
        require(arrays, path, "features", "segments", "raw_segments", "redundancy")
        require(metadata, path, "threshold", "patterns", "parameters")
        features = np.asarray(arrays["features"], dtype=float)
        if features.ndim != 2 or features.shape[1] != 3 or not np.all(np.isfinite(features)):
            raise ModelFileError(f"{path}: field 'features' has shape {features.shape} or "
                                 "non-finite values, expected finite (T, 3)")
        count = metadata["patterns"]
        if not isinstance(count, int) or count < 1:
            raise ModelFileError(f"{path}: field 'patterns' is {count!r}, expected an integer "
                                 "≥ 1")
        networks = []
        for k in range(count):
            prefix = f"{NETWORK_PREFIX}{k}_"
            network = CNLPCA.from_arrays(arrays, path, prefix)
            if len(network.offset) != 3:
                raise ModelFileError(f"{path}: field '{prefix}offset' has {len(network.offset)} "
                                     "components, expected 3 (the features')")
            networks.append(network)
        segments = _segments(arrays, "segments", path, len(features), count)
        raw = _segments(arrays, "raw_segments", path, len(features))
        redundancy = np.asarray(arrays["redundancy"], dtype=float)
        if redundancy.shape != (len(raw), len(raw)):
            raise ModelFileError(f"{path}: field 'redundancy' has shape {redundancy.shape}, "
                                 f"expected {(len(raw), len(raw))} (one row per raw segment)")
        threshold, parameters = metadata["threshold"], metadata["parameters"]
        if not isinstance(threshold, int | float):
            raise ModelFileError(f"{path}: field 'threshold' is {threshold!r}, expected a "
                                 "number")
        if not isinstance(parameters, dict):
            raise ModelFileError(f"{path}: field 'parameters' is {parameters!r}, expected an "
                                 "object")
        return cls(features, segments, raw, networks, redundancy, float(threshold), parameters)


def reduce_features(data, parameters: SegmentationParameters) -> np.ndarray:
    """(T, 3) features of (T, D) data, normalised per column first (§2.3)."""
    x = frames_matrix(data, "motion data", min_rows=parameters.initial_points)
    q, _, _, moving = standardise(x)
    if moving.sum() < 3:
        raise ConstantDataError(f"only {int(moving.sum())} columns move; need at least 3")
    if parameters.reduce == "pca":
        return q @ np.linalg.svd(q, full_matrices=False)[2][:3].T
    network = NLPCA.fit(q, 3, parameters.nlpca_hidden, parameters.seed, max_iter=300)
    return network.encode(q)


def _grow_segments(features: np.ndarray, p: SegmentationParameters, progress: bool):
    total = len(features)
    floor = p.mse_floor * float(np.mean(features.var(axis=0)))
    segments, networks = [], []
    start = 0
    bar = tqdm(total=total, desc="segmenting", unit="frame", disable=not progress)
    while start < total:
        if total - start < p.initial_points and segments:
            # Too few points left for a network of their own: the last segment takes them.
            last = segments.pop()
            segments.append(Segment(last.start, total, last.pattern))
            networks.append(networks.pop().trained(features[last.start:total], p.max_iter))
            break
        stop = min(start + p.initial_points, total)
        bar.update(stop - start)
        network = CNLPCA.fit(features[start:stop], p.hidden, p.seed, p.max_iter)
        mse_old = network.mse(features[start:stop])
        while stop < total:
            candidate = min(stop + p.n, total)
            grown = network.trained(features[start:candidate], p.max_iter)
            mse_new = grown.mse(features[start:candidate])
            if mse_new >= (1 + p.alpha) * max(mse_old, floor):
                break
            network, mse_old, stop = grown, mse_new, candidate
            bar.update(p.n)
        segments.append(Segment(start, stop, len(segments)))
        networks.append(network)
        start = stop
    bar.close()
    return segments, networks


def _distance(network: CNLPCA, points: np.ndarray) -> float:
    """Mean distance between (N, 3) points and the network's output for them, feature units."""
    return float(np.mean(np.linalg.norm(network.reconstruct(points) - points, axis=1)))


def redundancy(networks: list[CNLPCA], points: list[np.ndarray] | None = None,
               samples: int = 100) -> np.ndarray:
    """(S, S) D_ij = 1/d_avg² for i < j (Table 2.2); 0 on and below the diagonal.

    points: each network's (N_k, 3) training points → the "points" measure; None → "curve"."""
    count = len(networks)
    table = np.zeros((count, count))
    for i in range(count):
        curve = networks[i].curve(samples)
        for j in range(i + 1, count):
            if points is None:
                distance = _distance(networks[j], curve)
            else:
                distance = min(_distance(networks[j], points[i]),
                               _distance(networks[i], points[j]))
            table[i, j] = 1.0 / max(distance, 1e-12) ** 2
    return table


def _merge(features, raw, networks, threshold, p):
    """Table 2.2: (pattern of each raw segment, one network per pattern)."""
    members = [[k] for k in range(len(raw))]
    patterns = list(networks)

    def points(group: list[int]) -> np.ndarray:
        return np.vstack([features[raw[k].start:raw[k].stop] for k in group])

    while len(patterns) > 1:
        scores = redundancy(patterns, [points(group) for group in members]
                            if p.merge_metric == "points" else None)
        i, j = np.unravel_index(np.argmax(scores), scores.shape)
        if scores[i, j] <= threshold:
            break
        members[i] += members.pop(j)
        patterns.pop(j)
        patterns[i] = patterns[i].trained(points(members[i]), p.max_iter)
    label = {k: index for index, group in enumerate(members) for k in group}
    return [label[k] for k in range(len(raw))], patterns


def _best_path(errors: np.ndarray, penalty: float) -> tuple[np.ndarray, float]:
    """Viterbi: (T,) pattern per frame minimising Σ errors[label_t, t] + penalty·(changes), and
    that cost. errors: (K, T) squared reconstruction errors."""
    count, total = errors.shape
    cost = errors[:, 0].copy()
    came_from = np.zeros((total, count), dtype=int)
    for t in range(1, total):
        best = int(np.argmin(cost))
        switched = cost[best] + penalty
        stay = cost <= switched
        came_from[t] = np.where(stay, np.arange(count), best)
        cost = np.where(stay, cost, switched) + errors[:, t]
    labels = np.zeros(total, dtype=int)
    labels[-1] = int(np.argmin(cost))
    for t in range(total - 1, 0, -1):
        labels[t - 1] = came_from[t, labels[t]]
    return labels, float(cost.min())


def _core(features: np.ndarray, mine: np.ndarray, margin: int) -> np.ndarray:
    """The (N, 3) frames of one pattern (mask ``mine``) at least ``margin`` frames from a change
    of pattern, or all its frames when none are that far."""
    changes = np.flatnonzero(np.diff(mine)) + 0.5
    frames = np.arange(len(mine))
    far = (np.min(np.abs(frames[:, None] - changes), axis=1) >= margin if len(changes)
           else np.ones(len(mine), dtype=bool))
    return features[mine & far] if np.count_nonzero(mine & far) >= 3 else features[mine]


def _reallocate(features, networks, p):
    """Step 3: ((T,) pattern per frame, the networks that gave it — retrained between passes on
    the frames of their pattern away from its changes)."""
    labels = np.zeros(len(features), dtype=int)
    for round_ in range(p.rounds):
        errors = np.array([np.sum((net.reconstruct(features) - features) ** 2, axis=1)
                           for net in networks])
        penalty = p.switch_frames * float(np.mean(errors.min(axis=0)))
        kept = list(range(len(networks)))
        labels, cost = _best_path(errors, penalty)
        while len(kept) > 1:
            trials = [_best_path(errors[[k for k in kept if k != drop]], penalty)
                      for drop in kept]
            best = int(np.argmin([trial_cost for _, trial_cost in trials]))
            if trials[best][1] >= (1 + p.alpha) * cost:
                break
            kept.pop(best)
            labels, cost = trials[best]
        labels = np.asarray(kept)[labels]
        used = [k for k in range(len(networks)) if np.any(labels == k)]
        labels = np.searchsorted(used, labels)
        networks = [networks[k] for k in used]
        if round_ < p.rounds - 1:
            # Fresh networks, trained away from the changes: a warm start would keep the lobe a
            # network grew to reach the other pattern's frames next to a change, and keep them.
            networks = [CNLPCA.fit(_core(features, labels == k, p.initial_points // 2),
                                   p.hidden, p.seed, p.max_iter) for k in range(len(used))]
    return labels, networks


def _runs(labels: np.ndarray) -> list[Segment]:
    """Maximal runs of equal labels as segments."""
    starts = [0, *np.flatnonzero(np.diff(labels) != 0) + 1, len(labels)]
    return [Segment(int(a), int(b), int(labels[a])) for a, b in pairwise(starts)]


def _segment_table(segments: list[Segment]) -> np.ndarray:
    """(S, 3) int rows start, stop, pattern: how segments are stored."""
    return np.array([[s.start, s.stop, s.pattern] for s in segments], dtype=int).reshape(-1, 3)


def _segments(arrays: dict, name: str, path, frames: int,
              patterns: int | None = None) -> list[Segment]:
    """The segments of a stored table; ``ModelFileError`` unless they are (S, 3) integer rows
    of frames inside [0, frames) and patterns below ``patterns`` (None: S, as raw segments
    number their own)."""
    table = arrays[name]
    if table.ndim != 2 or table.shape[1] != 3 or table.dtype.kind not in "iu":
        raise ModelFileError(f"{path}: field '{name}' has shape {table.shape} and dtype "
                             f"{table.dtype}, expected integer (S, 3) rows start, stop, pattern")
    patterns = len(table) if patterns is None else patterns
    for start, stop, pattern in table.tolist():
        if not 0 <= start < stop <= frames or not 0 <= pattern < patterns:
            raise ModelFileError(f"{path}: field '{name}' has the row {[start, stop, pattern]}, "
                                 f"expected 0 ≤ start < stop ≤ {frames} and 0 ≤ pattern < "
                                 f"{patterns}")
    return [Segment(start, stop, pattern) for start, stop, pattern in table.tolist()]


def segment(data, parameters: SegmentationParameters | None = None,
            progress: bool = False) -> Segmentation:
    """Segment (T, D) motion data (e.g. joint angles, rad) into periodic patterns."""
    p = parameters or SegmentationParameters()
    features = reduce_features(data, p)
    raw, networks = _grow_segments(features, p, progress)
    radius = np.sqrt(np.mean(np.sum((features - features.mean(axis=0)) ** 2, axis=1)))
    threshold = p.threshold or 1.0 / (p.merge_distance * radius) ** 2
    raw_points = [features[s.start:s.stop] for s in raw]
    table = redundancy(networks, raw_points if p.merge_metric == "points" else None)
    pattern_of, patterns = _merge(features, raw, networks, threshold, p)
    labels = np.repeat(pattern_of, [s.stop - s.start for s in raw])
    if p.switch_frames and p.rounds and len(patterns) > 1:
        labels, patterns = _reallocate(features, patterns, p)
    return Segmentation(features, _runs(labels), raw, patterns, table, float(threshold),
                        {**p.__dict__, "threshold": float(threshold)})


def concatenate(clips: list[np.ndarray]) -> tuple[np.ndarray, list[int]]:
    """Clips (T_k, D) joined end to end: ((ΣT_k, D) data, frames where clips 2, 3 … start)."""
    if not clips:
        raise InsufficientDataError("no clips to join")
    arrays = [frames_matrix(c, f"clip {k}", columns=np.shape(clips[0])[-1])
              for k, c in enumerate(clips)]
    return np.vstack(arrays), [int(v) for v in np.cumsum([len(a) for a in arrays])[:-1]]
