"""Automatic segmentation of a long motion into periodic patterns with CNLPCA (thesis §2.2–2.3).

Preprocessing (§2.3): each column is normalised to zero mean and unit variance (still columns
dropped), then reduced to 3-D features, by a Kramer NLPCA network as in the thesis (20-25-3-25-20)
or, faster and deterministic, by linear PCA.

Segmentation (Table 2.1): a fresh CNLPCA network gets the first ``initial_points`` points, then
``n`` more at a time in temporal order; after each addition it is trained again (warm-started)
and the addition is kept while MSE_new < (1 + α)·max(MSE_old, floor). Otherwise the n points are
rejected and start the next network. floor = mse_floor × (mean variance of the features per
coordinate): it stops a network that fits its first points almost exactly from rejecting the next
ones for a rise that is small in absolute terms (training noise); it should sit near the noise.

Redundancy minimisation (Table 2.2): for segments i < j, d_avg is the mean distance between
network i's closed curve (θ swept over [0, 2π)) and network j's output for that curve as input;
D_ij = 1/d_avg². While the largest D_ij exceeds ``threshold``, the two patterns are merged and one
network is trained again on all their points. ``threshold`` defaults to 1/(merge_distance·s)²,
with s the RMS distance of the features from their mean.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from eigenpose.arrays import frames_matrix, standardise
from eigenpose.exceptions import ConstantDataError, InsufficientDataError
from eigenpose.nlpca import CNLPCA, NLPCA
from hoap2_description.fileio import save_archive, software_versions


@dataclass(frozen=True)
class SegmentationParameters:
    """The thesis's free parameters and ours.

    n: points added per step (Table 2.1). alpha: allowed relative MSE rise (0 < α < 1).
    initial_points: points a new network starts from. mse_floor: share of the features' mean
    variance per coordinate below which MSE changes are ignored (see module doc).
    merge_distance: default threshold scale, in units of the features' RMS radius.
    threshold: D_ij above which two patterns merge (feature units⁻²); None = from merge_distance.
    reduce: "pca" or "nlpca" (20-D → 3-D preprocessing). hidden: CNLPCA hidden nodes (thesis 3).
    nlpca_hidden: NLPCA encoding/decoding nodes (thesis 25). max_iter: L-BFGS iterations per
    training. seed: initial weights of every network.
    """

    n: int = 10
    alpha: float = 0.2
    initial_points: int = 20
    mse_floor: float = 0.005
    merge_distance: float = 0.15
    threshold: float | None = None
    reduce: str = "pca"
    hidden: int = 3
    nlpca_hidden: int = 25
    max_iter: int = 100
    seed: int = 0
    window: int | None = None
    restarts: int = 1
    merge_metric: str = "curve"
    whiten: bool = False
    refine: int = 0

    def __post_init__(self) -> None:
        if self.n < 1 or self.initial_points < 3:
            raise InsufficientDataError("n must be ≥ 1 and initial_points ≥ 3")
        if not 0 < self.alpha < 1:
            raise InsufficientDataError(f"alpha is {self.alpha}, expected 0 < α < 1")
        if self.reduce not in ("pca", "nlpca"):
            raise InsufficientDataError(f"reduce is '{self.reduce}', expected 'pca' or 'nlpca'")


@dataclass(frozen=True)
class Segment:
    """Frames [start, stop) assigned to one network; pattern: index into ``networks``."""

    start: int
    stop: int
    pattern: int


@dataclass
class Segmentation:
    """features: (T, 3) reduced data. segments: in temporal order, patterns after merging.
    raw_segments: before merging. networks: one CNLPCA per pattern. redundancy: (S, S) D_ij of
    the raw segments (i < j; 0 elsewhere), feature units⁻². threshold: the D used."""

    features: np.ndarray
    segments: list[Segment]
    raw_segments: list[Segment]
    networks: list[CNLPCA]
    redundancy: np.ndarray
    threshold: float
    parameters: dict[str, Any] = field(default_factory=dict)

    @property
    def boundaries(self) -> list[int]:
        """Frames where a new raw segment starts (the first frame excluded)."""
        return [s.start for s in self.segments[1:]]

    @property
    def pattern_count(self) -> int:
        return len(self.networks)


def reduce_features(data, parameters: SegmentationParameters) -> np.ndarray:
    """(T, 3) features of (T, D) data, normalised per column first (§2.3)."""
    x = frames_matrix(data, "motion data", min_rows=parameters.initial_points)
    q, _, _, moving = standardise(x)
    if moving.sum() < 3:
        raise ConstantDataError(f"only {int(moving.sum())} columns move; need at least 3")
    if parameters.reduce == "pca":
        f = q @ np.linalg.svd(q, full_matrices=False)[2][:3].T
        return f / f.std(axis=0) if parameters.whiten else f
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
        network = min((CNLPCA.fit(features[start:stop], p.hidden, p.seed + k, p.max_iter)
                       for k in range(p.restarts)), key=lambda net: net.mse(features[start:stop]))
        def recent(net, end):
            return net.mse(features[max(start, end - (p.window or total)):end])
        mse_old = recent(network, stop)
        while stop < total:
            candidate = min(stop + p.n, total)
            grown = network.trained(features[start:candidate], p.max_iter)
            mse_new = recent(grown, candidate)
            if mse_new >= (1 + p.alpha) * max(mse_old, floor):
                break
            network, mse_old, stop = grown, mse_new, candidate
            bar.update(p.n)
        segments.append(Segment(start, stop, len(segments)))
        networks.append(network)
        start = stop
    bar.close()
    return segments, networks


def redundancy(networks: list[CNLPCA], samples: int = 100, points=None, metric="curve") -> np.ndarray:
    """(S, S) D_ij = 1/d_avg² for i < j (Table 2.2); 0 on and below the diagonal."""
    count = len(networks)
    table = np.zeros((count, count))
    def dist(net, x):
        return np.mean(np.linalg.norm(net.reconstruct(x) - x, axis=1))
    for i in range(count):
        curve = networks[i].curve(samples)
        for j in range(i + 1, count):
            if metric == "curve":
                distance = dist(networks[j], curve)
            elif metric == "points_min":
                distance = min(dist(networks[j], points[i]), dist(networks[i], points[j]))
            elif metric == "points_mean":
                distance = 0.5 * (dist(networks[j], points[i]) + dist(networks[i], points[j]))
            elif metric == "curve_sym":
                distance = 0.5 * (dist(networks[j], curve) + dist(networks[i], networks[j].curve(samples)))
            table[i, j] = 1.0 / max(distance, 1e-12) ** 2
    return table


def segment(data, parameters: SegmentationParameters | None = None,
            progress: bool = False) -> Segmentation:
    """Segment (T, D) motion data (e.g. joint angles, rad) into periodic patterns."""
    p = parameters or SegmentationParameters()
    features = reduce_features(data, p)
    raw, networks = _grow_segments(features, p, progress)
    radius = np.sqrt(np.mean(np.sum((features - features.mean(axis=0)) ** 2, axis=1)))
    threshold = p.threshold or 1.0 / (p.merge_distance * radius) ** 2
    members = [[k] for k in range(len(raw))]
    def pts():
        return [np.vstack([features[raw[k].start: raw[k].stop] for k in g]) for g in members]
    table = redundancy(networks, points=pts(), metric=p.merge_metric)
    patterns = list(networks)
    while len(patterns) > 1:
        scores = redundancy(patterns, points=pts(), metric=p.merge_metric)
        i, j = np.unravel_index(np.argmax(scores), scores.shape)
        if scores[i, j] <= threshold:
            break
        members[i] += members.pop(j)
        patterns.pop(j)
        points = np.vstack([features[raw[k].start: raw[k].stop] for k in members[i]])
        patterns[i] = patterns[i].trained(points, p.max_iter)
    label = {k: index for index, group in enumerate(members) for k in group}
    merged = []
    for k, s in enumerate(raw):
        if merged and merged[-1].pattern == label[k]:
            merged[-1] = Segment(merged[-1].start, s.stop, label[k])
        else:
            merged.append(Segment(s.start, s.stop, label[k]))
    if p.refine:
        merged = _refined(features, merged, patterns, p.refine)
    return Segmentation(features, merged, raw, patterns, table, float(threshold),
                        {**p.__dict__, "threshold": float(threshold)})


def _refined(features, segments, networks, reach):
    errors = np.array([np.sum((net.reconstruct(features) - features) ** 2, axis=1) for net in networks])
    out = list(segments)
    for k in range(1, len(out)):
        a, b = out[k - 1], out[k]
        lo, hi = max(a.start + 1, b.start - reach), min(b.stop - 1, b.start + reach)
        cuts = np.arange(lo, hi + 1)
        cost = [errors[a.pattern, lo:c].sum() + errors[b.pattern, c:hi].sum() for c in cuts]
        cut = int(cuts[int(np.argmin(cost))])
        out[k - 1] = Segment(a.start, cut, a.pattern)
        out[k] = Segment(cut, b.stop, b.pattern)
    return out


def concatenate(clips: list[np.ndarray]) -> tuple[np.ndarray, list[int]]:
    """Clips (T_k, D) joined end to end: ((ΣT_k, D) data, frames where clips 2, 3 … start)."""
    if not clips:
        raise InsufficientDataError("no clips to join")
    arrays = [frames_matrix(c, f"clip {k}", columns=np.shape(clips[0])[-1])
              for k, c in enumerate(clips)]
    return np.vstack(arrays), [int(v) for v in np.cumsum([len(a) for a in arrays])[:-1]]


def save_segmentation(result: Segmentation, path) -> Path:
    """Write a ``Segmentation`` archive (networks are not stored; ``segment`` re-creates them)."""
    def table(segments):
        return np.array([[s.start, s.stop, s.pattern] for s in segments], dtype=int)

    return save_archive(path, "Segmentation",
                        {"features": result.features, "segments": table(result.segments),
                         "raw_segments": table(result.raw_segments),
                         "redundancy": result.redundancy},
                        {"parameters": result.parameters, "software": software_versions()})
