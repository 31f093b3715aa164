"""Deformation gradients (``reference/algorithms.md`` 5): triangle frames, the gradient operator, the split
into rotation and stretch and their blend, the cotangent Laplacian.
"""
import numba
import numpy as np
import scipy.sparse as sparse
from scipy.spatial.transform import Rotation


def _triangle_frames(vertices, faces):
    """Per-triangle frames ``[v2 - v1, v3 - v1, v4 - v1]`` as columns, with the fourth vertex off the plane.

    ``v4 - v1 = n / sqrt(|n|)`` for ``n = (v2 - v1) x (v3 - v1)``, so the offset scales like an edge.

    Parameters
    ----------
    vertices : (..., n, 3) float64
    faces : (m, 3) int64

    Returns
    -------
    (..., m, 3, 3) float64
    """
    corners = vertices[..., faces, :]
    first_edge = corners[..., 1, :] - corners[..., 0, :]
    second_edge = corners[..., 2, :] - corners[..., 0, :]
    normal = np.cross(first_edge, second_edge)
    length = np.linalg.norm(normal, axis=-1, keepdims=True)
    offset = normal / np.sqrt(np.maximum(length, np.finfo(float).tiny))
    return np.stack([first_edge, second_edge, offset], axis=-1)


def _triangle_areas(vertices, faces):
    corners = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)


def _gradient_operator(faces, vertex_count, inverse_frames, face_scale):
    """Sparse map from one coordinate of the vertices to that row of every triangle's deformation gradient,
    with the fourth vertices eliminated.

    Row ``3 j + c`` gives ``T_j[axis, c]``: with ``E = [x2 - x1, x3 - x1, x4 - x1]`` and ``T = E V^-1``, the
    weight of x1 is minus the column sum of ``V^-1``. Each fourth vertex x4 appears in its own triangle's three
    rows only, with weights ``b_j`` (the last row of ``V_j^-1``), so the best x4 for any vertex positions is
    found in closed form; what remains is the projection ``P_j = I - b_j b_j^T / |b_j|^2`` of those three rows.
    The projected rows give exactly the least-squares problem with the fourth vertices as unknowns (Sumner and
    Popovic 2004) over a third of the unknowns: ``|P (G x - f)|^2``, where ``G^T P = (P G)^T`` applies the
    projection on the way into the normal equations and ``f^T P f = |f|^2 - sum_j (u_j^T f_j)^2`` in Gram
    matrices, with ``u_j = b_j / |b_j|``.

    Returns
    -------
    gradient : (3 m, n) scipy.sparse.csr_matrix
        The projected operator ``P G``, rows scaled by ``face_scale``.
    fourth_directions : (m, 3) float64
        The unit vectors ``u_j``.
    """
    face_count = len(faces)
    fourth_directions = inverse_frames[:, 2, :] / np.linalg.norm(inverse_frames[:, 2, :], axis=1, keepdims=True)
    projectors = np.eye(3) - fourth_directions[:, :, None] * fourth_directions[:, None, :]
    vertex_weights = np.concatenate([-inverse_frames.sum(axis=1)[:, None], inverse_frames[:, :2]], axis=1)
    vertex_weights = projectors @ vertex_weights.transpose(0, 2, 1) * face_scale[:, None, None]   # (m, c, 3)
    rows = np.repeat(np.arange(3 * face_count), 3)
    columns = np.broadcast_to(faces[:, None, :], (face_count, 3, 3)).reshape(-1)
    gradient = sparse.csr_matrix((vertex_weights.reshape(-1), (rows, columns)), shape=(3 * face_count, vertex_count))
    return gradient, fourth_directions


def _split_gradients(gradients, faces):
    """Polar decomposition ``T = R S`` of every gradient, with rotations as neighbour-consistent log vectors.

    Parameters
    ----------
    gradients : (k, m, 3, 3) float64
    faces : (m, 3) int64

    Returns
    -------
    log_rotations : (k, m, 3) float64
        Axis times angle of each R.
    stretches : (k, m, 3, 3) float64
        Symmetric S (a reflection, from a flipped triangle, stays in S so that R is a rotation).
    """
    left, singular_values, right = np.linalg.svd(gradients)
    flipped = np.linalg.det(left @ right) < 0
    left[flipped, :, 2] *= -1
    singular_values[flipped, 2] *= -1
    rotations = left @ right
    stretches = (right.swapaxes(-1, -2) * singular_values[..., None, :]) @ right
    log_rotations = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_rotvec().reshape(gradients.shape[:2] + (3,))
    return _choose_consistent_logs(log_rotations, faces), stretches


def _choose_consistent_logs(log_rotations, faces):
    """Pick, for rotations beyond 90 degrees, the log (angle a or a - 2 pi) that agrees with the neighbours.

    A rotation near pi has two nearly equal logs; blending logs of neighbouring triangles that picked
    opposite ones would tear the mesh (Sumner et al. 2005, footnote 1).
    """
    adjacency = _face_adjacency(faces)
    neighbour_count = np.maximum(np.asarray(adjacency.sum(axis=1)).ravel(), 1)
    example_count, face_count = log_rotations.shape[:2]
    by_face = log_rotations.transpose(1, 0, 2).reshape(face_count, -1)
    neighbour_mean = (adjacency @ by_face / neighbour_count[:, None]).reshape(face_count, example_count, 3)
    neighbour_mean = neighbour_mean.transpose(1, 0, 2)
    angles = np.linalg.norm(log_rotations, axis=-1, keepdims=True)
    alternative = log_rotations * (1 - 2 * np.pi / np.maximum(angles, np.pi / 2))
    closer = np.linalg.norm(alternative - neighbour_mean, axis=-1) < np.linalg.norm(log_rotations - neighbour_mean,
                                                                                    axis=-1)
    use_alternative = (angles[..., 0] > np.pi / 2) & closer
    return np.where(use_alternative[..., None], alternative, log_rotations)


def _face_adjacency(faces):
    """(m, m) sparse 0/1 matrix of triangles sharing an edge."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    shared = (edges[1:] == edges[:-1]).all(axis=1)
    first, second = owner[:-1][shared], owner[1:][shared]
    adjacency = sparse.coo_matrix((np.ones(len(first)), (first, second)), shape=(len(faces), len(faces)))
    return (adjacency + adjacency.T).tocsr()


def _cotangent_laplacian(vertices, faces):
    """(n, n) positive semi-definite cotangent Laplacian (half-cotangent weights per edge)."""
    corners = vertices[faces]
    rows, columns, weights = [], [], []
    for corner in range(3):
        after, before = (corner + 1) % 3, (corner + 2) % 3
        first = corners[:, after] - corners[:, corner]
        second = corners[:, before] - corners[:, corner]
        cotangent = np.sum(first * second, axis=1) / np.maximum(
            np.linalg.norm(np.cross(first, second), axis=1), np.finfo(float).tiny)
        rows.append(faces[:, after])
        columns.append(faces[:, before])
        weights.append(cotangent / 2)
    rows, columns, weights = map(np.concatenate, (rows, columns, weights))
    count = len(vertices)
    edge_weights = sparse.coo_matrix((weights, (rows, columns)), shape=(count, count))
    edge_weights = (edge_weights + edge_weights.T).tocsr()
    return sparse.diags(np.asarray(edge_weights.sum(axis=1)).ravel()) - edge_weights


@numba.njit(cache=True)
def _blend_rotations_and_stretches(weights, log_rotations, stretches, fourth_directions, out, fourth):
    """Blended gradients ``T_j(w) = exp(sum_i w_i log R_ij) (sum_i w_i S_ij)`` and their derivatives by w.

    The derivative of the exponential is exact: ``d exp(theta) = exp(theta) [J_r(theta) d theta]_x`` with
    the right Jacobian ``J_r``, so ``dT/dw_i = R ([J_r log R_i]_x S + S_i)``.

    Parameters
    ----------
    weights : (k,) float64
    log_rotations : (m, 3, k) float64
    stretches : (m, 3, 3, k) float64
    fourth_directions : (m, 3) float64
        ``u_j`` of `_gradient_operator`.
    out : (m, 3, 3, k + 1) float64
        Filled with ``out[j, c, b, 0] = T_j[b, c]`` and ``out[j, c, b, 1 + i] = dT_j[b, c] / dw_i``.
    fourth : (m, 3, k + 1) float64
        Filled with ``fourth[j, b, p] = sum_c u_j[c] out[j, c, b, p]``, for projected Gram matrices.
    """
    face_count, _, example_count = log_rotations.shape
    theta = np.empty(3)
    stretch = np.empty((3, 3))
    rotation = np.empty((3, 3))
    jacobian = np.empty((3, 3))
    tangent = np.empty((3, example_count))
    moved = np.empty((3, example_count))
    for face in range(face_count):
        for a in range(3):
            theta[a] = 0.0
            for i in range(example_count):
                theta[a] += weights[i] * log_rotations[face, a, i]
            for c in range(3):
                total = 0.0
                for i in range(example_count):
                    total += weights[i] * stretches[face, a, c, i]
                stretch[a, c] = total
        angle_squared = theta[0] ** 2 + theta[1] ** 2 + theta[2] ** 2
        angle = np.sqrt(angle_squared)
        if angle < 1e-2:
            sine_term = 1.0 - angle_squared / 6.0 + angle_squared ** 2 / 120.0
            cosine_term = 0.5 - angle_squared / 24.0 + angle_squared ** 2 / 720.0
            cubic_term = 1.0 / 6.0 - angle_squared / 120.0 + angle_squared ** 2 / 5040.0
        else:
            sine_term = np.sin(angle) / angle
            cosine_term = (1.0 - np.cos(angle)) / angle_squared
            cubic_term = (angle - np.sin(angle)) / (angle_squared * angle)
        # skew = [theta]_x, skew @ skew = theta theta^T - |theta|^2 I
        for a in range(3):
            for b in range(3):
                square = theta[a] * theta[b] - (angle_squared if a == b else 0.0)
                rotation[a, b] = (1.0 if a == b else 0.0) + cosine_term * square
                jacobian[a, b] = (1.0 if a == b else 0.0) + cubic_term * square
        rotation[0, 1] -= sine_term * theta[2]
        rotation[1, 0] += sine_term * theta[2]
        rotation[0, 2] += sine_term * theta[1]
        rotation[2, 0] -= sine_term * theta[1]
        rotation[1, 2] -= sine_term * theta[0]
        rotation[2, 1] += sine_term * theta[0]
        jacobian[0, 1] += cosine_term * theta[2]
        jacobian[1, 0] -= cosine_term * theta[2]
        jacobian[0, 2] -= cosine_term * theta[1]
        jacobian[2, 0] += cosine_term * theta[1]
        jacobian[1, 2] += cosine_term * theta[0]
        jacobian[2, 1] -= cosine_term * theta[0]
        for a in range(3):
            for i in range(example_count):
                tangent[a, i] = (jacobian[a, 0] * log_rotations[face, 0, i] + jacobian[a, 1] * log_rotations[face, 1, i]
                                 + jacobian[a, 2] * log_rotations[face, 2, i])
        for c in range(3):
            for b in range(3):
                out[face, c, b, 0] = rotation[b, 0] * stretch[0, c] + rotation[b, 1] * stretch[1, c] \
                    + rotation[b, 2] * stretch[2, c]
            for i in range(example_count):
                moved[0, i] = tangent[1, i] * stretch[2, c] - tangent[2, i] * stretch[1, c] + stretches[face, 0, c, i]
                moved[1, i] = tangent[2, i] * stretch[0, c] - tangent[0, i] * stretch[2, c] + stretches[face, 1, c, i]
                moved[2, i] = tangent[0, i] * stretch[1, c] - tangent[1, i] * stretch[0, c] + stretches[face, 2, c, i]
            for b in range(3):
                for i in range(example_count):
                    out[face, c, b, 1 + i] = rotation[b, 0] * moved[0, i] + rotation[b, 1] * moved[1, i] \
                        + rotation[b, 2] * moved[2, i]
        for b in range(3):
            for i in range(example_count + 1):
                fourth[face, b, i] = fourth_directions[face, 0] * out[face, 0, b, i] \
                    + fourth_directions[face, 1] * out[face, 1, b, i] + fourth_directions[face, 2] * out[face, 2, b, i]
