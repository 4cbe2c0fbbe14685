"""Map a skeleton to the standard targets by its structure, whatever its joints are called.

A BVH clip carries its hierarchy (``MarkerTrajectory.metadata["parents"]``); a marker set of
joint centres has none, and its tree is taken as the minimum spanning tree of how much each
pair's distance varies over the clip (the two ends of a bone keep their distance). On that tree,
with z up and the subject facing +x (the readers' up-axis and heading rules):

- the feet are the lowest leaf and the lowest leaf of another limb (more than half the body's
  height away along the tree); the joint where their chains meet is the pelvis;
- each leg is the chain from the pelvis to a foot; its two longest consecutive bones are the
  thigh and the shank (hip, knee, ankle), and the next joint beyond the ankle is the toe;
- the spine is the chain from the pelvis up to the highest leaf: its first joint more than
  ``WAIST_HEIGHT_SHARE`` of the body's height above the hips is the waist (lumbar joint), the
  joint nearest the shoulders' height is the neck (the torso target), and the first joint
  above the neck by ``HEAD_SHARE`` of the way to the top is the head;
- the arms are the two longest chains (at least ``ARM_MIN_SHARE`` of the height, ending above
  ``ARM_MIN_HEIGHT_SHARE`` of it) that leave the spine between the pelvis and the top;
  shoulder, elbow and wrist are found like hip, knee and ankle;
- left is the side of up × forward = +y: of the two legs (arms), the one whose hip (shoulder)
  lies further along +y.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import minimum_spanning_tree

from retarget.exceptions import MissingMarkersError
from retarget.markers import MarkerTrajectory
from retarget.markerset import TOPOLOGY, MarkerMean, MarkerSet
from retarget.presets import skeleton_markerset

FOOT_SEPARATION_SHARE = 0.5  # of the body's height: tree distance between the two feet, at least
WAIST_HEIGHT_SHARE = 0.05  # of the height above the hips: the first spine joint that high
HEAD_SHARE = 0.35  # of the way from the neck to the top of the spine chain
NECK_SHARE = 0.87  # of the spine's height: where the neck sits when there are no arms
ARM_MIN_SHARE = 0.25  # of the height: shorter side chains (eyes, jaw, breasts) are not arms
ARM_MIN_HEIGHT_SHARE = 0.3  # of the height above the floor: a lower chain end (a skeleton's
# ground-level root helper) is not a hand
MIN_SEEN_SHARE = 0.5  # a point seen in fewer frames than this takes no part
COINCIDENT_SHARE = 0.02  # of the height: joints closer than this are one point (zero bones)


@dataclass(frozen=True)
class SkeletonMapping:
    """Which joint drives which standard target. joints: target -> joint name (the pelvis:
    the two hips, whose mean it is); tree: how the tree was found."""

    joints: dict[str, tuple[str, ...]]
    tree: str

    def markerset(self) -> MarkerSet:
        return skeleton_markerset(TOPOLOGY, f"mapped by structure ({self.tree})",
                                  {target: [MarkerMean(names)]
                                   for target, names in self.joints.items()})


def map_skeleton(traj: MarkerTrajectory) -> SkeletonMapping:
    """The structural mapping of ``traj`` (module rules); ``MissingMarkersError`` naming the
    file when no two legs can be found."""
    seen = traj.valid.mean(axis=0) >= MIN_SEEN_SHARE
    if seen.sum() < 4:
        raise MissingMarkersError(f"{traj.source}: too few points seen to map a skeleton "
                                  f"({int(seen.sum())})")
    skeleton = _Skeleton(traj, seen)
    return SkeletonMapping(skeleton.mapping(), skeleton.tree)


class _Skeleton:
    """The tree of one clip's points, with median heights and bone lengths."""

    def __init__(self, traj: MarkerTrajectory, seen: np.ndarray):
        self.traj = traj
        self.height_of = np.nanmedian(traj.positions[:, :, 2], axis=0)
        parents = traj.metadata.get("parents")
        if parents is not None and len(parents) == len(traj.names):
            self.edges = [(i, p) for i, p in enumerate(parents) if p >= 0]
            self.tree = "the file's hierarchy"
        else:
            self.edges = _spanning_tree(traj.positions, traj.valid, seen)
            self.tree = "spanning tree of rigid distances"
        self.neighbours: dict[int, list[int]] = {i: [] for i in range(len(traj.names))}
        for a, b in self.edges:
            self.neighbours[a].append(b)
            self.neighbours[b].append(a)
        self.seen = seen
        self._bones: dict[tuple[int, int], float] = {}
        heights = self.height_of[seen]
        self.floor = float(np.min(heights))
        self.body_height = float(np.max(heights) - self.floor)

    def distance(self, a: int, b: int) -> float:
        """Median distance between points a and b over the frames both are seen, m."""
        both = self.traj.valid[:, a] & self.traj.valid[:, b]
        if not both.any():
            return 0.0
        return float(np.median(np.linalg.norm(self.traj.positions[both, a]
                                              - self.traj.positions[both, b], axis=1)))

    def path(self, start: int, goal: int) -> list[int]:
        """Nodes from ``start`` to ``goal`` along the tree."""
        previous = {start: -1}
        queue = [start]
        while queue:
            node = queue.pop(0)
            if node == goal:
                break
            for other in self.neighbours[node]:
                if other not in previous:
                    previous[other] = node
                    queue.append(other)
        nodes = [goal]
        while previous[nodes[-1]] != -1:
            nodes.append(previous[nodes[-1]])
        return nodes[::-1]

    def tree_length(self, nodes: list[int]) -> float:
        """Length of a path along the tree, m (sum of its bones)."""
        return sum(self._bone(a, b) for a, b in itertools.pairwise(nodes))

    def _bone(self, a: int, b: int) -> float:
        key = (min(a, b), max(a, b))
        if key not in self._bones:
            self._bones[key] = self.distance(a, b)
        return self._bones[key]

    def leaves(self) -> list[int]:
        """Seen points at the end of a chain (one neighbour), excluding a hierarchy's root."""
        has_parent = {a for a, _ in self.edges}
        return [i for i, n in self.neighbours.items()
                if len(n) == 1 and self.seen[i] and (i in has_parent or self.tree != "the "
                                                     "file's hierarchy")]

    def mapping(self) -> dict[str, tuple[str, ...]]:
        names = self.traj.names
        leaves = self.leaves()
        by_height = sorted(leaves, key=lambda i: self.height_of[i])
        if not by_height:
            raise MissingMarkersError(f"{self.traj.source}: no chain ends to map a skeleton")
        foot_a = by_height[0]
        foot_b = next((i for i in by_height[1:] if self.tree_length(self.path(foot_a, i))
                       > FOOT_SEPARATION_SHARE * self.body_height), None)
        if foot_b is None:
            raise MissingMarkersError(f"{self.traj.source}: no two legs found in its "
                                      "skeleton (one low chain end only)")
        between = self.path(foot_a, foot_b)
        top = by_height[-1]
        up_path = self.path(foot_a, top)
        pelvis_node = max((n for n in between if n in up_path), key=up_path.index)
        legs = [self._limb(self.path(pelvis_node, foot)) for foot in (foot_a, foot_b)]
        if any(leg is None for leg in legs):
            raise MissingMarkersError(f"{self.traj.source}: a leg chain has fewer than two "
                                      "bones")
        spine = self.path(pelvis_node, top)
        joints: dict[str, tuple[str, ...]] = {}
        left, right = self._sides(legs, "hip")
        joints["pelvis"] = (names[left["hip"]], names[right["hip"]])
        hips_height = float(np.mean([self.height_of[left["hip"]], self.height_of[right["hip"]]]))
        arms = self._arms(spine)
        neck = self._neck(spine, arms, hips_height)
        waist = next((n for n in spine[1:spine.index(neck)]
                      if self.height_of[n] - hips_height
                      > WAIST_HEIGHT_SHARE * self.body_height), None)
        if waist is not None:
            joints["waist"] = (names[waist],)
        joints["torso"] = (names[neck],)
        above = spine[spine.index(neck) + 1:]
        if above:
            rise = self.height_of[top] - self.height_of[neck]
            head = next(n for n in above
                        if self.height_of[n] >= self.height_of[neck] + HEAD_SHARE * rise)
            joints["head"] = (names[head],)
        for side, leg in (("left", left), ("right", right)):
            joints |= {f"{side}_{role}": (names[node],) for role, node in leg.items()}
        if len(arms) == 2:
            for side, arm in zip(("left", "right"), self._sides(arms, "hip"), strict=True):
                joints |= {f"{side}_{role}": (names[arm[key]],) for role, key in
                           (("shoulder", "hip"), ("elbow", "knee"), ("wrist", "ankle"))}
        return joints

    def _limb(self, chain: list[int]) -> dict[str, int] | None:
        """hip/knee/ankle (and toe) of a chain from its root: the two longest consecutive
        bones end at the knee and the ankle."""
        points = [chain[0]]
        for node in chain[1:]:
            if self.seen[node] and (self.distance(points[-1], node)
                                    > COINCIDENT_SHARE * self.body_height):
                points.append(node)
        if len(points) < 4:
            return None
        bones = [self.distance(a, b) for a, b in itertools.pairwise(points)]
        k = int(np.argmax([bones[i] + bones[i + 1] for i in range(len(bones) - 1)]))
        roles = {"hip": points[k], "knee": points[k + 1], "ankle": points[k + 2]}
        if k + 3 < len(points):
            roles["toe"] = points[k + 3]
        return roles

    def _sides(self, limbs: list[dict[str, int]], root: str) -> list[dict[str, int]]:
        """The two limbs ordered left, right: left lies further along +y (z up × x forward)."""
        lateral = np.nanmedian(self.traj.positions[:, limbs[0][root], 1]
                               - self.traj.positions[:, limbs[1][root], 1])
        return limbs if lateral > 0 else limbs[::-1]

    def _arms(self, spine: list[int]) -> list[dict[str, int]]:
        """The two longest side chains off the spine (between the pelvis and the top)."""
        on_spine = set(spine)
        candidates = []
        for attach in spine[1:-1]:
            for first in self.neighbours[attach]:
                if first in on_spine:
                    continue
                leaves = self._leaves_beyond(first, attach)
                far = [(self.tree_length(self.path(attach, leaf)), leaf) for leaf in leaves
                       if self.height_of[leaf] > self.floor + ARM_MIN_HEIGHT_SHARE
                       * self.body_height]
                if far:
                    length, leaf = max(far)
                    if length >= ARM_MIN_SHARE * self.body_height:
                        candidates.append((length, attach, leaf))
        candidates.sort(reverse=True)
        arms = [self._limb(self.path(attach, leaf)) for _, attach, leaf in candidates[:2]]
        return [arm for arm in arms if arm is not None] if len(arms) == 2 else []

    def _leaves_beyond(self, first: int, attach: int) -> list[int]:
        """Seen chain ends of the subtree that starts at ``first``, away from ``attach``."""
        found, stack, visited = [], [first], {attach, first}
        while stack:
            node = stack.pop()
            onward = [n for n in self.neighbours[node] if n not in visited]
            if not onward and self.seen[node]:
                found.append(node)
            visited.update(onward)
            stack += onward
        return found

    def _neck(self, spine: list[int], arms: list[dict[str, int]], hips_height: float) -> int:
        """The spine joint nearest the shoulders' height (without arms: ``NECK_SHARE`` of the
        way up from the hips to the top)."""
        candidates = spine[1:-1] or spine
        if arms:
            level = float(np.mean([self.height_of[arm["hip"]] for arm in arms]))
        else:
            level = hips_height + NECK_SHARE * (self.height_of[spine[-1]] - hips_height)
        return min(candidates, key=lambda n: abs(self.height_of[n] - level))


def _spanning_tree(positions: np.ndarray, valid: np.ndarray, seen: np.ndarray
                   ) -> list[tuple[int, int]]:
    """Edges of the minimum spanning tree over the seen points, by the spread (std, m) of each
    pair's distance over the clip plus a thousandth of its length (so that among rigid pairs the
    nearest, the bone, is taken)."""
    index = np.flatnonzero(seen)
    count = len(index)
    cost = np.zeros((count, count))
    for a in range(count):
        for b in range(a + 1, count):
            both = valid[:, index[a]] & valid[:, index[b]]
            if both.sum() < 2:
                continue
            d = np.linalg.norm(positions[both, index[a]] - positions[both, index[b]], axis=1)
            cost[a, b] = np.std(d) + 1e-3 * np.mean(d) + 1e-9
    tree = minimum_spanning_tree(csr_matrix(cost)).tocoo()
    return [(int(index[a]), int(index[b])) for a, b in zip(tree.row, tree.col, strict=True)]
