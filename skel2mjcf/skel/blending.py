"""Linear blend skinning kernels of the SKEL forward function, over blend weights stored by
vertex blocks with only their bones (:class:`BlockWeights`), and the plan that poses the
skeleton (bone) mesh by gathering its vertices by bone (skel2mjcf/SKEL_MATH.md §4.8, §4.9).

Points are stored coordinate-major ("structure of arrays", (B, 3, V)) so that every step
runs on contiguous planes. Transforms are (B, J, 3, 4) affine matrices ``[rot | trans]``.
Every kernel computes in the dtype of its arrays (float64 or float32); none imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

#: Bytes one blending chunk may use for its per-vertex transforms: small enough to stay in
#: cache (about 12 float64 frames of a 6890-vertex skin), large enough for efficient BLAS.
_BLEND_CHUNK_BYTES = 8 * 2**20
#: Runs of consecutive rigid bone vertices shorter than this are posed with the blended
#: ones: one BLAS call per run costs more than gathering a few vertices.
_MIN_RIGID_RUN = 32
#: The fixed cost of one more weight block (one more BLAS call), in vertex-bone products:
#: measured best for one frame and for a chunk of frames of the SKEL skin.
_BLOCK_OVERHEAD = 500


def chunk_frames(num_verts: int, itemsize: int) -> int:
    """Frames per blending chunk: their per-vertex transforms fill :data:`_BLEND_CHUNK_BYTES`.

    ``itemsize``: bytes per value (8 for float64, 4 for float32).
    """
    return max(1, _BLEND_CHUNK_BYTES // (num_verts * 12 * itemsize))


@dataclass(frozen=True)
class BlockWeights:
    """Blend weights (J, V) stored by contiguous vertex blocks, each over only the bones
    that weigh on it, so that blending skips the (mostly zero) other weights.

    Each vertex has weight on few of the J bones, and neighbouring vertex ids mostly share
    them: a block's per-vertex transforms are one BLAS product with its few bones'
    transforms. Sums of the same nonzero terms as dense blending: equal to round-off.
    """

    blocks: tuple[tuple[int, int, np.ndarray, np.ndarray], ...]  # (first, stop, bones, weights)
    num_verts: int  # V

    @classmethod
    def build(cls, weights_t: np.ndarray) -> BlockWeights:
        """The blocks of the transposed weights ``weights_t`` (J, V). Greedy from the first
        vertex: a block takes in the next vertex while that costs fewer vertex-bone products
        than starting a new block (:data:`_BLOCK_OVERHEAD` for the new BLAS call)."""
        nonzero = weights_t != 0.0
        # Each vertex's bones as the bits of one integer (J = 24 bones fit in int64).
        masks = (nonzero.T * (1 << np.arange(len(weights_t)))).sum(axis=1).tolist()
        cuts, mask, start = [0], 0, 0
        for vertex, vertex_mask in enumerate(masks):
            grown = mask | vertex_mask
            extend = grown.bit_count() * (vertex + 1 - start)
            split = mask.bit_count() * (vertex - start) + _BLOCK_OVERHEAD + vertex_mask.bit_count()
            if extend <= split:
                mask = grown
            else:
                cuts.append(vertex)
                mask, start = vertex_mask, vertex
        cuts.append(weights_t.shape[1])
        blocks = []
        for first, stop in pairwise(cuts):
            bones = np.flatnonzero(nonzero[:, first:stop].any(axis=1))
            blocks.append((first, stop, bones, np.ascontiguousarray(weights_t[bones, first:stop])))
        return cls(tuple(blocks), weights_t.shape[1])

    def astype(self, dtype: np.dtype) -> BlockWeights:
        """The same blocks with their weights in ``dtype``."""
        blocks = tuple((a, b, bones, w.astype(dtype)) for a, b, bones, w in self.blocks)
        return BlockWeights(blocks, self.num_verts)

    @property
    def dtype(self) -> np.dtype:
        """The float dtype of the weights."""
        return self.blocks[0][3].dtype

    def blend_rows(self, rows: np.ndarray, out: np.ndarray) -> None:
        """``out = rows @ W`` (R, V) for ``rows`` (R, J): each block's columns from its
        bones' columns of ``rows``."""
        for first, stop, bones, weights in self.blocks:
            np.matmul(rows[:, bones], weights, out=out[:, first:stop])


def blend_chunk(
    weights: BlockWeights,
    transforms: np.ndarray,
    points: np.ndarray,
    out: np.ndarray,
    offset: np.ndarray | None = None,
) -> None:
    """LBS of one small chunk of frames into ``out`` (b, 3, V), coordinate-major.

    ``weights`` (J, V), ``transforms`` (b, J, 3, 4), ``points`` (b or 1, 3, V);
    ``offset`` (b, 3), when given, is added to every blended point (a translation applied
    after the blend, e.g. SKEL's ``trans``). The per-vertex transforms come from one BLAS
    product per weight block; the chunk is small enough that they stay in cache for the
    multiply-adds.
    """
    b, num_bones = transforms.shape[:2]
    flat = transforms.reshape(b, num_bones, 12).transpose(0, 2, 1).reshape(b * 12, num_bones)
    # Row 12·f + 4·r + c of the product is entry (r, c) of frame f's per-vertex transforms.
    per_vertex = np.empty((b * 12, weights.num_verts), dtype=weights.dtype)
    weights.blend_rows(flat, per_vertex)
    per_vertex = per_vertex.reshape(b, 3, 4, -1)
    if offset is not None:
        per_vertex[:, :, 3] += offset[:, :, None]
    np.einsum("brcv,bcv->brv", per_vertex[:, :, :3], points, out=out)
    out += per_vertex[:, :, 3]


def blend_transforms(
    weights: BlockWeights,
    transforms: np.ndarray,
    points: np.ndarray,
    offset: np.ndarray | None = None,
) -> np.ndarray:
    """Linear blend skinning: ``Σ_i W[i, v] · transforms[b, i] · [points[b, :, v]; 1]``
    (+ ``offset[b]``) (skel2mjcf/SKEL_MATH.md §4.8, §4.9), in metres, in the frame of the
    transforms' output.

    ``weights`` (J, V), ``transforms`` (B, J, 3, 4), ``points`` (B or 1, 3, V), ``offset``
    None or (B, 3); returns (B, 3, V) in the dtype of ``weights``. Frames are blended in
    small chunks (see :func:`blend_chunk`), which bounds peak memory and keeps the work in
    cache.
    """
    batch = transforms.shape[0]
    num_verts = weights.num_verts
    out = np.empty((batch, 3, num_verts), dtype=weights.dtype)
    transforms = transforms.astype(weights.dtype, copy=False)
    chunk = chunk_frames(num_verts, weights.dtype.itemsize)
    for start in range(0, batch, chunk):
        stop = min(batch, start + chunk)
        pts = points[start:stop] if points.shape[0] == batch else points
        part = None if offset is None else offset[start:stop]
        blend_chunk(weights, transforms[start:stop], pts, out[start:stop], part)
    return out


def one_hot_columns(weights: np.ndarray) -> np.ndarray:
    """For each row of ``weights`` (V, J), the column holding a weight of exactly 1 when all
    its other weights are exactly 0, else -1 (V,). Blending such a row with transforms
    ``X`` gives ``X[column]`` itself."""
    nonzero = weights != 0.0
    column = np.argmax(weights, axis=1)
    rigid = (nonzero.sum(axis=1) == 1) & (weights[np.arange(len(weights)), column] == 1.0)
    return np.where(rigid, column, -1)


def _segment_ids(segments: tuple[tuple[int, int], ...] | list[tuple[int, int]]) -> np.ndarray:
    """The vertex ids (n,) of the ``(first, stop)`` ranges ``segments``, in order."""
    return np.concatenate([np.arange(start, stop) for start, stop in segments] or [[]]).astype(int)


def compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """The affine product ``outer · inner`` of (..., 3, 4) transforms (broadcasting)."""
    product = outer[..., :3] @ inner
    product[..., 3] += outer[..., 3]
    return product


@dataclass(frozen=True)
class BoneMeshPlan:
    """How to align and pose the skeleton mesh without dense (Nk × 24) blending.

    The mesh is posed as ``skel_v = Σ_i W_skel[v, i] · P_i · Σ_k W_rigid[v, k] · K_k ·
    [t_v; 1]`` (skel2mjcf/SKEL_MATH.md §4.9). A *rigid* vertex has one-hot rows in both
    weight matrices (bone ``j`` for the pose, ``k`` for the alignment): it moves with the
    one composite transform ``P_j · K_k``. Rigid vertices come in long runs of consecutive
    vertices on the same bone pair, each posed by one BLAS product with the homogeneous
    template. The other (*blended*) vertices, where the spine and rib cage mix their bones,
    are blended in both steps over only the bones that weigh on them. Both are the same
    sums as dense blending, reordered: equal to round-off.
    """

    template_h: np.ndarray  # (4, Nk) homogeneous template [t; 1], coordinate-major, m
    runs: tuple[tuple[int, int, int], ...]  # (first vertex, stop, pair) of the rigid runs
    pair_pose_bones: np.ndarray  # (P,) pose bone j of each pair
    pair_align_bones: np.ndarray  # (P,) alignment bone k of each pair
    segments: tuple[tuple[int, int], ...]  # (first vertex, stop) of the blended vertices
    blended_template: np.ndarray  # (1, 3, n) their template, m
    align_weights: BlockWeights  # (24, n) their alignment weights
    pose_weights: BlockWeights  # (24, n) their pose weights

    @classmethod
    def build(
        cls, template: np.ndarray, weights: np.ndarray, weights_rigid: np.ndarray
    ) -> BoneMeshPlan:
        """The plan for the bone template ``template`` (Nk, 3) (each bone in its own unposed
        frame, m) with the pose weights ``weights`` and alignment weights ``weights_rigid``
        (Nk, 24): the model's ``skel_weights`` and ``skel_weights_rigid``."""
        pose_bone, align_bone = one_hot_columns(weights), one_hot_columns(weights_rigid)
        num_bones = weights.shape[1]
        key = np.where((pose_bone >= 0) & (align_bone >= 0), pose_bone * num_bones + align_bone, -1)
        starts = np.flatnonzero(np.diff(key, prepend=-2, append=-2))  # where runs begin
        runs, segments = [], []
        for start, stop in pairwise(starts.tolist()):
            if key[start] >= 0 and stop - start >= _MIN_RIGID_RUN:
                runs.append((start, stop, int(key[start])))
            elif segments and segments[-1][1] == start:
                segments[-1] = (segments[-1][0], stop)
            else:
                segments.append((start, stop))
        pairs = sorted({k for *_, k in runs})
        blended = _segment_ids(segments)
        template_h = np.concatenate([template.T, np.ones((1, len(template)))])
        return cls(
            template_h=np.ascontiguousarray(template_h),
            runs=tuple((start, stop, pairs.index(k)) for start, stop, k in runs),
            pair_pose_bones=np.array(pairs, dtype=int) // num_bones,
            pair_align_bones=np.array(pairs, dtype=int) % num_bones,
            segments=tuple(segments),
            blended_template=np.ascontiguousarray(template[blended].T)[None],
            align_weights=BlockWeights.build(weights_rigid[blended].T),
            pose_weights=BlockWeights.build(weights[blended].T),
        )

    def astype(self, dtype: np.dtype) -> BoneMeshPlan:
        """The same plan with its float arrays in ``dtype``."""
        return BoneMeshPlan(
            template_h=self.template_h.astype(dtype),
            runs=self.runs,
            pair_pose_bones=self.pair_pose_bones,
            pair_align_bones=self.pair_align_bones,
            segments=self.segments,
            blended_template=self.blended_template.astype(dtype),
            align_weights=self.align_weights.astype(dtype),
            pose_weights=self.pose_weights.astype(dtype),
        )

    @property
    def blended(self) -> np.ndarray:
        """Ids of the blended vertices (n,), in the order of their arrays."""
        return _segment_ids(self.segments)

    @property
    def num_verts(self) -> int:
        """Nk, the number of skeleton-mesh vertices."""
        return self.template_h.shape[1]

    def pose(
        self, align: np.ndarray, skinning: np.ndarray | None, offset: np.ndarray | None = None
    ) -> np.ndarray:
        """The skeleton mesh (B, 3, Nk), coordinate-major, m, SKEL world frame.

        ``align`` (B or 1, 24, 3, 4): the alignment transforms ``K_k`` (float64);
        ``skinning`` (B, 24, 3, 4): the pose transforms ``P_i = G_i · Translate(-J_i)``
        (float64), or None for the mesh aligned to the T pose, ``v_align``; ``offset``
        (B, 3): added to every vertex of the result (SKEL's ``trans``), or None. Computed in
        the dtype of the plan: the composite transforms are formed in float64, then rounded.
        """
        dtype = self.template_h.dtype
        moves = align if skinning is None else skinning
        batch = moves.shape[0]
        out = np.empty((batch, 3, self.num_verts), dtype=dtype)
        if self.runs:
            composite = align.take(self.pair_align_bones, axis=1)
            if skinning is not None:
                composite = compose(skinning.take(self.pair_pose_bones, axis=1), composite)
            if offset is not None:
                composite[..., 3] += offset[:, None]
            # Pair-major, so that each pair's (B·3, 4) block is one contiguous matrix.
            pair_major = np.ascontiguousarray(composite.transpose(1, 0, 2, 3), dtype=dtype)
            blocks = pair_major.reshape(-1, batch * 3, 4)
            rows = out.reshape(batch * 3, self.num_verts)
            for start, stop, pair in self.runs:
                np.matmul(blocks[pair], self.template_h[:, start:stop], out=rows[:, start:stop])
        if self.segments:
            aligned = blend_transforms(
                self.align_weights,
                align,
                self.blended_template,
                offset if skinning is None else None,
            )
            if skinning is not None:
                aligned = blend_transforms(self.pose_weights, skinning, aligned, offset)
            first = 0
            for start, stop in self.segments:
                out[:, :, start:stop] = aligned[:, :, first : first + stop - start]
                first += stop - start
        return out
