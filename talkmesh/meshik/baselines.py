"""The baselines MeshIK is measured against: a harmonic (Laplacian) deformation and a linear blend of examples.
"""
import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg

from talkmesh.meshik.examples import check_vertex_ids
from talkmesh.meshik.gradients import _cotangent_laplacian
from talkmesh.meshik.solver import _check_examples


def harmonic_deform(neutral, faces, handles, targets):
    """Baseline without examples: move the handles and spread their displacement harmonically.

    Minimizes the cotangent-Laplacian (Dirichlet) energy of the displacement field with the handles'
    displacements fixed. With x,y-only targets the handles keep their neutral depth.

    Parameters
    ----------
    neutral : (n, 3) float
    faces : (m, 3) int
    handles : (h,) int
    targets : (h, 3) or (h, 2) float

    Returns
    -------
    (n, 3) float64
    """
    neutral = np.asarray(neutral, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    handles = check_vertex_ids(handles, len(neutral), "harmonic_deform handles")
    targets = np.asarray(targets, dtype=np.float64)
    laplacian = _cotangent_laplacian(neutral, faces)
    free = np.setdiff1d(np.arange(len(neutral)), handles)
    handle_displacement = np.zeros((len(handles), 3))
    handle_displacement[:, :targets.shape[1]] = targets - neutral[handles, :targets.shape[1]]
    free_block = laplacian[free][:, free]
    # A tiny diagonal keeps vertices of handle-free components at rest instead of making the system singular.
    free_block = free_block + 1e-10 * free_block.diagonal().mean() * sparse.identity(len(free))
    solve = scipy.sparse.linalg.factorized(free_block.tocsc())
    right_side = -(laplacian[free][:, handles] @ handle_displacement)
    displacement = np.zeros_like(neutral)
    displacement[handles] = handle_displacement
    displacement[free] = np.column_stack([solve(right_side[:, axis]) for axis in range(3)])
    return neutral + displacement


def linear_blend(examples, handles, targets, reference=0, regularization=1e-6):
    """Baseline: blendshape weights fitted to the handle targets by least squares, applied to all vertices.

    ``vertices = rest + sum_i w_i (examples[i] - rest)``, with ``w`` minimizing the handles' squared distance
    to the targets (x and y only for (h, 2) targets) plus a small ridge term.

    Parameters
    ----------
    examples : sequence of (n, 3) float
    handles : (h,) int
    targets : (h, 3) or (h, 2) float
    reference : int
    regularization : float
        Ridge weight relative to the mean squared handle displacement of the examples.

    Returns
    -------
    vertices : (n, 3) float64
    weights : (k,) float64
        Weight of each example (the reference's is 0).
    """
    examples = _check_examples(examples, reference)
    handles = check_vertex_ids(handles, examples.shape[1], "linear_blend handles")
    targets = np.asarray(targets, dtype=np.float64)
    rest = examples[reference]
    changes = examples - rest                                                     # (k, n, 3)
    columns = targets.shape[1]
    design = changes[:, handles, :columns].reshape(len(examples), -1).T          # (h * columns, k)
    offsets = (targets - rest[handles, :columns]).ravel()
    normal = design.T @ design
    normal += regularization * max(np.trace(normal) / len(normal), np.finfo(float).tiny) * np.eye(len(normal))
    weights = np.linalg.solve(normal, design.T @ offsets)
    return rest + np.tensordot(weights, changes, axes=1), weights
