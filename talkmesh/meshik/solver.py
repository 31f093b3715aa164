"""Mesh-based inverse kinematics (Sumner, Zwicker, Gotsman, Popović 2005): the MeshIK solver.

MeshIK poses a mesh so that a few handle vertices land on their targets while the rest of the mesh stays in
the space spanned by example meshes of one connectivity. A mesh is described by its deformation gradients:
for each triangle, the 3x3 map from the reference triangle (with a fourth vertex off its plane) to the posed
one. The solve looks for vertex positions whose gradients are closest to a blend of the examples' gradients,
over the blend weights too:

- ``space="linear"``: the blend is a weighted sum of the examples' gradients;
- ``space="nonlinear"``: each gradient is split into rotation and stretch (polar decomposition); rotations
  are blended through their logarithms, stretches linearly, so large rotations (a jaw hinge) do not shrink.

The handles are hard constraints (or soft, with ``constraint_weight``), so the system matrix
``A = G_u^T G_u`` of the free coordinates never changes: it is factored once (sparse Cholesky, cholespy) and
every Gauss-Newton iteration costs k + 1 back-substitutions per coordinate and a small k x k Schur system.
The triangles' fourth vertices are eliminated in closed form (see `_gradient_operator`), so the factored
system has one unknown per free vertex instead of one per vertex and triangle. The deformation gradients
themselves are in :mod:`talkmesh.meshik.gradients`, the baselines in :mod:`talkmesh.meshik.baselines`.

Why one module: the solver class, its Gauss-Newton system (``_System``, ``_Block``, ``_Mode``) and the bounded
weight solve share one factorization and the warm-start state of the last solve; apart, each would reach into
the other's private arrays.
"""
from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sparse
from cholespy import CholeskySolverD, MatrixType

from talkmesh.core.errors import InputError
from talkmesh.meshik.examples import check_triangles, check_vertex_ids
from talkmesh.meshik.gradients import (
    _blend_rotations_and_stretches,
    _gradient_operator,
    _split_gradients,
    _triangle_areas,
    _triangle_frames,
)

SPACES = ("linear", "nonlinear")
DEPTHS = ("blend", "free")

# Relative weight of the term that pins the otherwise free translation of an unconstrained depth block.
_ANCHOR_WEIGHT = 1e-8


class MeshIK:
    """Pose a mesh inside the space of example meshes so that handle vertices reach their targets.

    Parameters
    ----------
    examples : sequence of (n, 3) float
        Example meshes of one connectivity; ``examples[reference]`` is the rest pose. The reference takes
        part in the blend (its gradients are the identity).
    faces : (m, 3) int
        Triangles shared by all examples.
    handles : (h,) int
        Vertex ids whose positions `solve` is given.
    reference : int
        Index of the rest pose (neutral face) in ``examples``.
    space : {"nonlinear", "linear"}
        How example gradients are blended (see the module docstring).
    constraint_weight : float, optional
        ``None`` (default) makes the handles hard constraints. A number makes them soft: the squared distance
        of a handle from its target costs ``constraint_weight`` times one triangle's squared gradient error
        per squared mean edge length. Soft handles stop the mesh from chasing noisy targets.
    depth : {"blend", "free"}
        What fixes the handles' depth (z) when `solve` gets x and y only. ``"blend"``: the handles' depth is
        the vertex blend ``z_ref + sum_i w_i (z_i - z_ref)`` of the examples with the current weights, a hard
        (or soft) constraint solved jointly with the weights. ``"free"``: nothing; the example space decides
        the shape in depth, and only the depth translation (which x and y cannot tell) is pinned, weakly, to
        that vertex blend. Leave-one-out on the ICT face (3,200 vertices) favoured ``"blend"``: mean error
        2.75 / 0.66 / 0.57 % of face width against 3.30 / 0.74 / 0.66 for jawOpen / mouthFunnel /
        mouthSmile_L in the nonlinear space.
    smoothing : float
        Temporal smoothing of the weights: a penalty ``smoothing * scale * |w - w_previous|^2``, where the
        scale is the mean squared gradient change of the examples, so ``smoothing=1`` makes one unit of
        weight change cost as much as an average example's deformation.
    regularization : float
        A penalty ``regularization * scale * |w - w_rest|^2`` (same scale as ``smoothing``) that pulls the
        weights towards the rest pose: the ``k |w|^2`` term of Sumner et al. It decides the weights the
        handles cannot tell, which a real example set always has (an expression that moves no handle, or
        moves them only in depth when the targets are x,y only, or pairs such as jawLeft + jawRight and
        mouthLeft + mouthRight that move the handles alike); without it those weights are arbitrary, and
        with ``depth="blend"`` they set the handles' depth, so the solve can run off to infinity.
    max_iterations : int
        Gauss-Newton iterations per `solve` (nonlinear space).
    tolerance : float
        Stop when the weight update moves no vertex by more than ``tolerance`` times the reference's
        bounding-box diagonal.
    area_weighted : bool
        Weight each triangle's gradient error by its reference area, which makes the energy independent of
        how finely a region is meshed. Sumner et al. weight triangles equally.
    weight_bounds : (float, float), optional
        ``(lower, upper)`` bounds on every example weight but the rest pose's, e.g. ``(0, 1)`` for a
        blendshape set, whose expressions mix with weights in [0, 1]. Each solve then minimizes over the box
        (an active-set method on the k x k system). Unbounded (None, Sumner et al.'s) weights can cancel
        one expression against another; with noisy or x,y-only targets that moves the lips in depth where
        no handle sees it. Bounds need ``lower <= 0 <= upper``, so that the rest pose is allowed.
    handle_weights : (h,) float, optional
        With soft handles, a factor on each handle's ``constraint_weight``, >= 0; 0 leaves that handle free
        (its target is then ignored). A tracker that cannot place a point well (the inner mouth corners of a
        filmed face, where the lips meet out of sight) should not pull the mesh as hard as one it can.

    Attributes
    ----------
    weights : (k,) float64
        Blend weights of the last solve (the warm start of the next one); ``reset`` restores the rest pose.
    iterations : int
        Gauss-Newton iterations the last solve took.
    """

    def __init__(self, examples, faces, handles, reference=0, space="nonlinear", *, constraint_weight=None,
                 depth="blend", smoothing=0.0, regularization=1e-4, max_iterations=20, tolerance=5e-4,
                 area_weighted=False, weight_bounds=None, handle_weights=None):
        self.examples = _check_examples(examples, reference)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.reference = int(reference)
        rest = self.examples[self.reference]
        check_triangles(rest, self.faces, "MeshIK examples[reference]")
        self.handles = check_vertex_ids(handles, rest.shape[0], "MeshIK handles")
        if space not in SPACES:
            raise InputError("MeshIK space", f"is {space!r}", f"choose one of {SPACES}")
        if depth not in DEPTHS:
            raise InputError("MeshIK depth", f"is {depth!r}", f"choose one of {DEPTHS}")
        if constraint_weight is not None and not constraint_weight > 0:
            raise InputError("MeshIK constraint_weight", f"is {constraint_weight!r}",
                             "give a positive number, or None for hard constraints")
        self.space, self.depth, self.constraint_weight = space, depth, constraint_weight
        if not regularization >= 0:
            raise InputError("MeshIK regularization", f"is {regularization!r}", "give a number >= 0")
        self.max_iterations, self.smoothing = int(max_iterations), float(smoothing)
        self.regularization = float(regularization)
        self.tolerance_distance = tolerance * np.linalg.norm(np.ptp(rest, axis=0))
        self._lower, self._upper = _weight_box(weight_bounds, len(self.examples), self.reference)
        self._handle_weights = _handle_factors(handle_weights, len(self.handles), constraint_weight)

        vertex_count, face_count = rest.shape[0], len(self.faces)
        self._vertex_count, self._face_count = vertex_count, face_count
        face_scale = np.sqrt(_triangle_areas(rest, self.faces)) if area_weighted else np.ones(face_count)
        inverse_frames = np.linalg.inv(_triangle_frames(rest, self.faces))
        self._gradient, self._fourth_directions = _gradient_operator(self.faces, vertex_count, inverse_frames, face_scale)
        gradients = _triangle_frames(self.examples, self.faces) @ inverse_frames   # (k, m, 3, 3)
        self._example_count = len(self.examples)
        if space == "linear":
            # (m, c, b, k): element [j, c, b, i] is T_ij[b, c], scaled like the gradient operator's rows.
            self._example_features = np.ascontiguousarray(
                gradients.transpose(1, 3, 2, 0) * face_scale[:, None, None, None])
        else:
            log_rotations, stretches = _split_gradients(gradients, self.faces)
            self._log_rotations = np.ascontiguousarray(log_rotations.transpose(1, 2, 0))        # (m, 3, k)
            self._stretches = np.ascontiguousarray(
                stretches.transpose(1, 2, 3, 0) * face_scale[:, None, None, None])           # (m, 3, 3, k)
        deviation = (gradients - np.eye(3)) * face_scale[None, :, None, None]
        weight_scale = float(np.mean(np.sum(deviation ** 2, axis=(1, 2, 3))))
        self._smoothing_weight = self.smoothing * weight_scale
        self._regularization_weight = self.regularization * weight_scale
        self._prior = self._regularization_weight * np.eye(self._example_count)
        self._rest_weights = np.zeros(self._example_count)
        self._rest_weights[self.reference] = 1.0
        edges = rest[self.faces[:, [1, 2, 0]]] - rest[self.faces]
        self._mean_edge = float(np.mean(np.linalg.norm(edges, axis=2)))
        self._mean_face_scale_squared = float(np.mean(face_scale ** 2))
        self._systems = {}
        self._modes = {}
        self.reset()

    def reset(self, weights=None):
        """Forget the previous solve: warm-start the next one from ``weights`` (default: the rest pose).

        Parameters
        ----------
        weights : (k,) float, optional
        """
        if weights is None:
            weights = np.zeros(self._example_count)
            weights[self.reference] = 1.0
        self.weights = np.array(weights, dtype=np.float64)
        self.iterations = 0
        self._contraction = 0.9

    def solve(self, targets):
        """Pose the mesh so that the handles reach ``targets``.

        Parameters
        ----------
        targets : (h, 3) or (h, 2) float
            Handle positions, in the order of ``handles``; with two columns only x and y are given and the
            handles' depth is chosen as set by ``depth``.

        Returns
        -------
        (n, 3) float64
            Vertex positions.
        """
        targets = np.asarray(targets, dtype=np.float64)
        handle_count = len(self.handles)
        if targets.ndim != 2 or targets.shape[0] != handle_count or targets.shape[1] not in (2, 3):
            raise InputError("MeshIK.solve targets", f"has shape {targets.shape}",
                             f"give ({handle_count}, 3) positions, or ({handle_count}, 2) for x and y only, "
                             "one row per handle")
        if not np.isfinite(targets).all():
            raise InputError("MeshIK.solve targets", "contains NaN or infinite values",
                             "drop or interpolate frames whose tracking failed")
        mode = self._mode(targets.shape[1])
        if self.space == "linear":
            return self._solve_linear(mode, targets)
        return self._solve_nonlinear(mode, targets)

    # -- set-up ----------------------------------------------------------------------------------------------

    def _system(self, kind):
        """The factored normal matrix of one coordinate block, built on first use."""
        if kind not in self._systems:
            soft_weight = None
            if kind == "soft":
                soft_weight = (self.constraint_weight * self._mean_face_scale_squared / self._mean_edge ** 2
                               * self._handle_weights)
            self._systems[kind] = _System(kind, self._gradient, self.handles, soft_weight)
        return self._systems[kind]

    def _mode(self, target_columns):
        """The coordinate blocks for 3D or x,y-only targets, built on first use."""
        if target_columns in self._modes:
            return self._modes[target_columns]
        constrained = "hard" if self.constraint_weight is None else "soft"
        blocks = [_Block(axis, self._system(constrained), target_column=axis) for axis in range(target_columns)]
        if target_columns == 2:
            if self.depth == "free":
                # Only the depth translation needs pinning; pin it to the blend of the examples' depths.
                system = self._system("anchored")
                rest_depths = self.examples[self.reference, :, 2]
                blocks.append(_Block(2, system, constant=system.anchor_rows(rest_depths),
                                     weight_rows=system.anchor_rows((self.examples[:, :, 2] - rest_depths).T)))
            else:
                system = self._system(constrained)
                rest_depth = self.examples[self.reference, self.handles, 2]
                depth_change = (self.examples[:, self.handles, 2] - rest_depth).T                   # (h, k)
                blocks.append(_Block(2, system, constant=system.target_rows @ rest_depth,
                                     weight_rows=np.asarray(system.target_rows @ depth_change),
                                     handle_depth=(rest_depth, depth_change)))
        mode = _Mode(blocks)
        if self.space == "linear":
            mode.linear_maps = self._linear_maps(mode)
        self._modes[target_columns] = mode
        return mode

    def _linear_maps(self, mode):
        """Dense maps from targets and previous weights to weights and vertices, for the linear space.

        In the linear space the blended gradients are ``Phi w`` with a constant ``Phi``, so the optimum is an
        affine function of the targets and the previous weights: one projection through each block's factor,
        done here once, leaves two small matrix products per frame.
        """
        k, h = self._example_count, len(self.handles)
        schur = self._smoothing_weight * np.eye(k) + self._prior
        maps = []
        for block in mode.blocks:
            system = block.system
            # Columns: one per handle target (target blocks only), the constant, then one per weight.
            target_count = h if block.target_column is not None else 0
            columns = np.zeros((system.rows, target_count + 1 + k))
            if target_count:
                columns[:, :h] = system.target_rows.toarray()
            else:
                columns[:, 0] = block.constant
            columns[:3 * self._face_count, target_count + 1:] = \
                self._example_features[:, :, block.axis, :].reshape(-1, k)
            if block.weight_rows is not None:
                columns[:, target_count + 1:] += block.weight_rows
            projected, solved = system.project(columns)
            fourth = np.einsum("jc,jcp->jp", self._fourth_directions,
                               columns[:3 * self._face_count].reshape(self._face_count, 3, -1))
            reduced = columns.T @ columns - fourth.T @ fourth - projected.T @ solved
            schur += reduced[target_count + 1:, target_count + 1:]
            handle_values = np.zeros((h, columns.shape[1]))
            if target_count:
                handle_values[:, :h] = np.eye(h)
            elif block.handle_depth is not None:
                handle_values[:, 0], handle_values[:, 1:] = block.handle_depth
            # Per frame: weights from inputs [targets, 1] through "to_weights", vertices from [inputs, weights].
            maps.append(_LinearMap(to_weights=reduced[target_count + 1:, :target_count + 1],
                                   to_vertices=system.vertices(solved, handle_values)))
        return schur, np.linalg.inv(schur), maps

    def _solve_linear(self, mode, targets):
        schur, inverse_schur, maps = mode.linear_maps
        block_inputs = [np.append(targets[:, block.target_column] if block.target_column is not None
                                  else np.zeros(0), 1.0) for block in mode.blocks]
        right_side = self._smoothing_weight * self.weights + self._prior @ self._rest_weights
        for block_map, block_input in zip(maps, block_inputs):
            right_side = right_side - block_map.to_weights @ block_input
        weights = inverse_schur @ right_side
        if self._lower is not None and ((weights < self._lower).any() or (weights > self._upper).any()):
            weights = _box_minimum(schur, right_side, self._lower, self._upper, self.weights)
        self.weights = weights
        self.iterations = 1
        vertices = np.empty((self._vertex_count, 3))
        for block, block_map, block_input in zip(mode.blocks, maps, block_inputs):
            vertices[:, block.axis] = block_map.to_vertices @ np.concatenate([block_input, self.weights])
        return vertices

    def _solve_nonlinear(self, mode, targets):
        k = self._example_count
        inputs = [block.inputs(targets) for block in mode.blocks]
        previous_weights = self.weights.copy()
        weights, step = self.weights.copy(), np.zeros(k)
        if self._lower is not None:
            weights = np.clip(weights, self._lower, self._upper)
        best_objective, best_weights = np.inf, weights
        # The returned vertices are off the optimum by about the next step, which Gauss-Newton shrinks by a
        # ratio learnt from the previous solves' consecutive steps: stop when that predicted step is small.
        last_step_size, ratios = None, []
        for iteration in range(1, self.max_iterations + 1):
            reduced, positions, displacement = self._linearize(mode, inputs, weights)
            smoothing_residual = weights - previous_weights
            rest_residual = weights - self._rest_weights
            objective = reduced[0, 0] + self._smoothing_weight * smoothing_residual @ smoothing_residual \
                + rest_residual @ self._prior @ rest_residual
            if objective > best_objective * (1 + 1e-9):
                # The Gauss-Newton model overshot (the objective rose): halve the step and try again.
                step = step / 2
                weights = best_weights + step
                last_step_size = None
                continue
            best_objective, best_weights = objective, weights
            schur = reduced[1:, 1:] + self._smoothing_weight * np.eye(k) + self._prior
            gradient = reduced[1:, 0] + self._smoothing_weight * smoothing_residual + self._prior @ rest_residual
            step = -np.linalg.solve(schur, gradient)
            if self._lower is not None:
                step = _box_minimum(schur, -gradient, self._lower - weights, self._upper - weights, np.zeros(k))
            step_vertices = displacement @ step
            weights = weights + step
            step_size = np.sqrt(np.max(np.sum(step_vertices ** 2, axis=1)))
            if last_step_size is not None and last_step_size > 0:
                ratios.append(step_size / last_step_size)
            last_step_size = step_size
            # the steps still to come add up to about step_size * ratio / (1 - ratio)
            if step_size * min(self._contraction / (1 - self._contraction), 1.0) < self.tolerance_distance:
                break
        if ratios:
            self._contraction = float(np.clip(max(max(ratios), 0.5 * self._contraction), 0.05, 0.9))
        self.weights, self.iterations = weights, iteration
        return positions + step_vertices

    def _linearize(self, mode, inputs, weights):
        """Project the blended gradients at ``weights`` and their Jacobian through every block's factor.

        Returns
        -------
        reduced : (k + 1, k + 1) float64
            ``X^T Q X`` summed over blocks, where ``X = [c, K]`` holds the wanted vector and its derivative by
            the weights and ``Q`` projects onto what the free unknowns cannot reach: entry [0, 0] is the
            objective, [1:, 0] minus half its gradient, [1:, 1:] the Gauss-Newton matrix.
        positions : (n, 3) float64
            The best vertex positions for the blended gradients at ``weights``.
        displacement : (n, 3, k) float64
            How those positions move per unit change of each weight.
        """
        k, face_rows = self._example_count, 3 * self._face_count
        features = np.empty((self._face_count, 3, 3, k + 1))
        fourth = np.empty((self._face_count, 3, k + 1))
        _blend_rotations_and_stretches(weights, self._log_rotations, self._stretches, self._fourth_directions,
                                       features, fourth)
        features = features.reshape(face_rows, 3, k + 1)
        reduced = np.zeros((k + 1, k + 1))
        positions = np.empty((self._vertex_count, 3))
        displacement = np.empty((self._vertex_count, 3, k))
        for system, members in mode.groups:
            # Blocks of one system are consecutive axes, so a slice selects them without copying.
            axes = slice(mode.blocks[members[0]].axis, mode.blocks[members[-1]].axis + 1)
            if system.rows == face_rows and len(members) == 3:
                columns = features
            else:
                columns = np.zeros((system.rows, len(members), k + 1))
                columns[:face_rows] = features[:, axes]
            for index, member in enumerate(members):
                block, (constant, _, _) = mode.blocks[member], inputs[member]
                columns[:, index, 0] += constant
                if block.weight_rows is not None:
                    columns[:, index, 1:] += block.weight_rows
                    columns[:, index, 0] += block.weight_rows @ weights
            projected, solved = system.project(columns.reshape(system.rows, -1))
            projected = projected.reshape(-1, len(members), k + 1)
            solved = solved.reshape(-1, len(members), k + 1)
            reduced += np.tensordot(columns, columns, axes=([0, 1], [0, 1]))
            reduced -= np.tensordot(fourth[:, axes], fourth[:, axes], axes=([0, 1], [0, 1]))
            reduced -= np.tensordot(projected, solved, axes=([0, 1], [0, 1]))
            for index, member in enumerate(members):
                _, handle_rest, handle_change = inputs[member]
                handle_values = np.zeros((len(self.handles), k + 1))
                if handle_change is not None:
                    handle_values[:, 0] = handle_rest + handle_change @ weights
                    handle_values[:, 1:] = handle_change
                elif handle_rest is not None:
                    handle_values[:, 0] = handle_rest
                mapped = system.vertices(solved[:, index], handle_values)
                axis = mode.blocks[member].axis
                positions[:, axis] = mapped[:, 0]
                displacement[:, axis] = mapped[:, 1:]
        return reduced, positions, displacement


@dataclass
class _Block:
    """One coordinate (x, y or z) of the solve: its factored system and where its handle values come from.

    Exactly one source: ``target_column`` (the targets give the handles), ``handle_depth`` (the handles follow
    the weights, with ``constant`` and ``weight_rows`` the matching wanted-vector rows) or neither (anchored).
    """

    axis: int
    system: "_System"
    target_column: int = None
    constant: np.ndarray = None     # (rows,) part of the wanted vector fixed at set-up
    weight_rows: np.ndarray = None  # (rows, k) part of the wanted vector linear in the weights
    handle_depth: tuple = None      # (rest (h,), change (h, k)): handle values = rest + change @ weights

    def inputs(self, targets):
        """(constant rows, handle values at rest or None, their change per weight or None) for one solve."""
        if self.target_column is not None:
            given = targets[:, self.target_column]
            return self.system.target_rows @ given, given, None
        if self.handle_depth is not None:
            return self.constant, self.handle_depth[0], self.handle_depth[1]
        return self.constant, None, None


@dataclass
class _LinearMap:
    to_weights: np.ndarray   # (k, p + 1): block inputs [targets, 1] to (minus) the weights' right-hand side
    to_vertices: np.ndarray  # (n, p + 1 + k): [inputs, weights] to the block's vertex coordinates


class _Mode:
    """The coordinate blocks for one kind of target (3D or x,y only), grouped by shared factor."""

    def __init__(self, blocks):
        self.blocks = blocks
        self.groups = []
        for index, block in enumerate(blocks):
            for system, members in self.groups:
                if system is block.system:
                    members.append(index)
                    break
            else:
                self.groups.append((block.system, [index]))
        self.linear_maps = None


class _System:
    """The least-squares system ``min |E y - c|^2`` of one coordinate block, with ``E^T E`` factored once.

    ``kind`` says how the handles enter:

    - ``"hard"``: handle coordinates are not unknowns; ``E`` is the gradient operator's free columns and the
      handles move to the right-hand side through ``target_rows = -G_c``.
    - ``"soft"``: every coordinate is unknown; ``E`` stacks ``sqrt(mu) S`` (S selects the handles; ``mu`` is
      one weight or one per handle) under the gradient operator, and ``target_rows`` puts ``sqrt(mu)`` times
      the targets beside it.
    - ``"anchored"``: no handles (depth under x,y-only targets); ``E`` stacks ``sqrt(eps) I`` under the gradient
      operator, pinning the translation that nothing else fixes.
    """

    def __init__(self, kind, gradient, handles, soft_weight=None):
        self.kind, self.handles = kind, handles
        vertex_count = gradient.shape[1]
        if kind == "hard":
            self.free = np.setdiff1d(np.arange(vertex_count), handles)
            matrix = gradient[:, self.free]
            self.target_rows = -gradient[:, handles].tocsr()
        elif kind == "soft":
            roots = np.broadcast_to(np.sqrt(soft_weight), (len(handles),))
            selection = sparse.csr_matrix((roots, (np.arange(len(handles)), handles)),
                                          shape=(len(handles), vertex_count))
            matrix = sparse.vstack([gradient, selection])
            self.target_rows = sparse.vstack([sparse.csr_matrix((gradient.shape[0], len(handles))),
                                              sparse.diags(roots)]).tocsr()
        else:
            self.anchor_weight = np.sqrt(_ANCHOR_WEIGHT * gradient.power(2).sum() / vertex_count)
            matrix = sparse.vstack([gradient, self.anchor_weight * sparse.identity(vertex_count)])
            self.target_rows = None
        self.rows = matrix.shape[0]
        self.transpose = matrix.T.tocsr()
        normal = (self.transpose @ matrix).tocoo()
        self.solver = CholeskySolverD(normal.shape[0], normal.row.astype(np.int32), normal.col.astype(np.int32),
                                      normal.data.astype(np.float64), MatrixType.COO)

    def anchor_rows(self, values):
        """Rows of the anchored system's wanted vector that pull the unknowns (u,) or (u, p) towards ``values``."""
        padding = np.zeros((self.rows - len(values),) + values.shape[1:])
        return np.concatenate([padding, self.anchor_weight * values])

    def project(self, columns):
        """``E^T X`` and ``(E^T E)^-1 E^T X`` for a (rows, p) array X."""
        projected = np.ascontiguousarray(self.transpose @ columns)
        solved = np.empty_like(projected)
        self.solver.solve(projected, solved)
        return projected, solved

    def vertices(self, solved, handle_values):
        """Vertex coordinates (n, p) from solved unknowns (u, p) and, for hard constraints, handle values (h, p)."""
        if self.kind != "hard":
            return solved
        result = np.empty((len(self.free) + len(self.handles), solved.shape[1]))
        result[self.free] = solved
        result[self.handles] = handle_values
        return result


def _weight_box(weight_bounds, example_count, reference):
    """Per-weight lower and upper bounds (k,) for ``weight_bounds``, the rest pose's unbounded; (None, None)."""
    if weight_bounds is None:
        return None, None
    try:
        lower, upper = (float(value) for value in weight_bounds)
    except (TypeError, ValueError):
        raise InputError("MeshIK weight_bounds", f"is {weight_bounds!r}", "give [lower, upper], or null") from None
    if not lower <= 0.0 <= upper or lower == upper:
        raise InputError("MeshIK weight_bounds", f"is [{lower:g}, {upper:g}]",
                         "give lower <= 0 <= upper (the rest pose has every other weight 0), e.g. [0, 1]")
    lowers, uppers = np.full(example_count, lower), np.full(example_count, upper)
    lowers[reference], uppers[reference] = -np.inf, np.inf
    return lowers, uppers


def _handle_factors(handle_weights, handle_count, constraint_weight):
    """Checked per-handle factors on the soft constraint weight: (h,) float64 (ones when None)."""
    if handle_weights is None:
        return np.ones(handle_count)
    factors = np.asarray(handle_weights, dtype=np.float64)
    if factors.shape != (handle_count,) or not (np.isfinite(factors) & (factors >= 0)).all() or not factors.any():
        raise InputError("MeshIK handle_weights", f"is {handle_weights!r}",
                         f"give {handle_count} finite factors >= 0, one per handle, not all 0")
    if constraint_weight is None and (factors != 1).any():
        raise InputError("MeshIK handle_weights", "needs soft handles",
                         "set constraint_weight to a number, or leave handle_weights out")
    return factors


@numba.njit(cache=True)
def _box_minimum(matrix, right_side, lower, upper, start):
    """Minimize ``w^T A w / 2 - b^T w`` over ``lower <= w <= upper`` (A positive definite), by active sets.

    Each round solves the free weights' system with the others held at their bounds; a weight that would
    leave its box stops the step at the bound and joins the held set, and when the step is whole, the held
    weight whose gradient most wants back inside is freed. The objective falls every round, so no set
    repeats and the loop ends at the box's optimum.

    Parameters
    ----------
    matrix : (k, k) float64
    right_side : (k,) float64
    lower, upper : (k,) float64
        May be infinite.
    start : (k,) float64
        Clipped into the box to start from (the previous solve's weights).

    Returns
    -------
    (k,) float64
    """
    count = len(right_side)
    weights = np.minimum(np.maximum(start, lower), upper)
    held = np.zeros(count, np.int64)  # -1 at the lower bound, 1 at the upper, 0 free
    for i in range(count):
        if weights[i] <= lower[i]:
            held[i] = -1
        elif weights[i] >= upper[i]:
            held[i] = 1
    tolerance = 1e-12 * (1.0 + np.max(np.abs(right_side)))
    for _ in range(10 * count + 10):
        free = np.flatnonzero(held == 0)
        wanted = weights.copy()
        if len(free):
            fixed = np.flatnonzero(held != 0)
            local = right_side[free] - matrix[free][:, fixed] @ weights[fixed]
            wanted[free] = np.linalg.solve(matrix[free][:, free], local)
        fraction, blocking, side = 1.0, -1, 0
        for i in free:
            change = wanted[i] - weights[i]
            if change < 0 and wanted[i] < lower[i]:
                limit, bound = (lower[i] - weights[i]) / change, -1
            elif change > 0 and wanted[i] > upper[i]:
                limit, bound = (upper[i] - weights[i]) / change, 1
            else:
                continue
            if limit < fraction:
                fraction, blocking, side = limit, i, bound
        weights = weights + fraction * (wanted - weights)
        if blocking >= 0:
            held[blocking] = side
            weights[blocking] = lower[blocking] if side == -1 else upper[blocking]
            continue
        gradient = matrix @ weights - right_side
        worst, release = tolerance, -1
        for i in range(count):
            pull = -gradient[i] if held[i] == -1 else (gradient[i] if held[i] == 1 else 0.0)
            if pull > worst:
                worst, release = pull, i
        if release < 0:
            return weights
        held[release] = 0
    return weights


def _check_examples(examples, reference):
    """Stack the example meshes into (k, n, 3) float64, with messages for the ways they can disagree."""
    arrays = [np.asarray(example, dtype=np.float64) for example in examples]
    if not arrays:
        raise InputError("MeshIK examples", "is empty", "give the neutral mesh and the expression meshes")
    for index, array in enumerate(arrays):
        if array.ndim != 2 or array.shape[1] != 3:
            raise InputError("MeshIK examples", f"example {index} has shape {array.shape}",
                             "give every example as an (n, 3) array of vertex positions")
        if len(array) != len(arrays[0]):
            raise InputError("MeshIK examples", f"example {index} has {len(array)} vertices, example 0 has "
                                                f"{len(arrays[0])}",
                             "give examples of one connectivity (load them with talkmesh.meshik.examples.load_examples)")
        if not np.isfinite(array).all():
            raise InputError("MeshIK examples", f"example {index} has NaN or infinite coordinates",
                             "repair or drop that example")
    if isinstance(reference, bool) or not isinstance(reference, (int, np.integer)) or \
            not 0 <= reference < len(arrays):
        raise InputError("MeshIK reference", f"is {reference!r}, with {len(arrays)} examples",
                         f"give the index (0 to {len(arrays) - 1}) of the neutral example")
    return np.stack(arrays)


