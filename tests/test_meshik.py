"""MeshIK on small synthetic example sets: reproduction, generalisation, rotations, x,y-only targets, speed-ups
and the errors users meet."""
import numpy as np
import pytest
from helpers.meshes import EXAMPLES, FACES, HANDLES, VERTICES, bend

from talkmesh.core.errors import InputError
from talkmesh.meshik.baselines import harmonic_deform, linear_blend
from talkmesh.meshik.solver import MeshIK

SIZE = np.linalg.norm(np.ptp(VERTICES, axis=0))


def max_error(vertices, truth):
    return float(np.max(np.linalg.norm(vertices - truth, axis=1)))


@pytest.mark.parametrize("space", ["linear", "nonlinear"])
def test_solve_reproduces_each_example_from_its_handles(space):
    # Without the weight prior (regularization), which costs about 2e-4 of the size here.
    solver = MeshIK(EXAMPLES, FACES, HANDLES, space=space, regularization=0.0)
    for index, example in enumerate(EXAMPLES):
        solver.reset()
        assert max_error(solver.solve(example[HANDLES]), example) < 1e-6 * SIZE
        assert solver.weights[index] == pytest.approx(1, abs=1e-6)


def test_heldout_bend_is_recovered_better_than_by_harmonic_deformation():
    heldout = bend(VERTICES, 0.7)
    targets = heldout[HANDLES]
    nonlinear = max_error(MeshIK(EXAMPLES, FACES, HANDLES).solve(targets), heldout)
    linear = max_error(MeshIK(EXAMPLES, FACES, HANDLES, space="linear").solve(targets), heldout)
    harmonic = max_error(harmonic_deform(VERTICES, FACES, HANDLES, targets), heldout)
    assert nonlinear < 0.1 * harmonic
    assert linear < 0.5 * harmonic


def test_nonlinear_space_follows_a_large_rotation_that_the_linear_space_shrinks():
    examples = [VERTICES, bend(VERTICES, 2.6)]
    heldout = bend(VERTICES, 1.3)
    handles = HANDLES[[0, 1, 10, 11, 12]]
    nonlinear = max_error(MeshIK(examples, FACES, handles).solve(heldout[handles]), heldout)
    linear = max_error(MeshIK(examples, FACES, handles, space="linear").solve(heldout[handles]), heldout)
    assert nonlinear < 0.01 * SIZE
    assert nonlinear < 0.2 * linear


@pytest.mark.parametrize("space, depth, tolerance", [
    ("linear", "free", 1e-6), ("linear", "blend", 1e-6), ("nonlinear", "blend", 0.04), ("nonlinear", "free", 0.07)])
def test_xy_only_targets_recover_depth_from_the_examples(space, depth, tolerance):
    # A linear blend of two examples: exact in the linear space, about 1% of the size away from the
    # nonlinear space even with 3D targets; the handles' x,y alone leave a bend and a bulge hard to tell apart.
    heldout = VERTICES + 0.6 * (EXAMPLES[2] - VERTICES) + 0.5 * (EXAMPLES[3] - VERTICES)
    # Without the weight prior, whose pull towards rest costs 2-3% of the size in depth here.
    solver = MeshIK(EXAMPLES, FACES, HANDLES, space=space, depth=depth, regularization=0.0)
    solved = solver.solve(heldout[HANDLES, :2])
    np.testing.assert_allclose(solved[HANDLES, :2], heldout[HANDLES, :2], atol=1e-9)
    assert max_error(solved, heldout) < tolerance * SIZE
    flat = max_error(harmonic_deform(VERTICES, FACES, HANDLES, heldout[HANDLES, :2]), heldout)
    assert max_error(solved, heldout) < 0.6 * flat


def test_warm_start_from_the_previous_frame_takes_fewer_iterations():
    frames = [bend(VERTICES, angle)[HANDLES] for angle in np.linspace(0.3, 0.9, 8)]
    warm = MeshIK(EXAMPLES, FACES, HANDLES)
    warm_iterations, cold_iterations = [], []
    for targets in frames:
        warm.solve(targets)
        warm_iterations.append(warm.iterations)
    cold = MeshIK(EXAMPLES, FACES, HANDLES)
    for targets in frames:
        cold.reset()
        cold.solve(targets)
        cold_iterations.append(cold.iterations)
    assert np.mean(warm_iterations[1:]) < np.mean(cold_iterations[1:])


def test_temporal_smoothing_keeps_weights_near_the_previous_frame():
    jumps = []
    for smoothing in (0.0, 1.0):
        solver = MeshIK(EXAMPLES, FACES, HANDLES, space="linear", smoothing=smoothing)
        solver.solve(EXAMPLES[0][HANDLES])
        before = solver.weights.copy()
        solver.solve(EXAMPLES[1][HANDLES])
        jumps.append(np.abs(solver.weights - before).max())
    assert jumps[1] < 0.8 * jumps[0]


@pytest.mark.parametrize("space", ["linear", "nonlinear"])
def test_soft_handles_give_way_to_a_noisy_target(space):
    noisy = EXAMPLES[1][HANDLES].copy()
    noisy[4] += [0.0, 0.05, 0.0]
    hard = MeshIK(EXAMPLES, FACES, HANDLES, space=space).solve(noisy)
    soft_solver = MeshIK(EXAMPLES, FACES, HANDLES, space=space, constraint_weight=1.0)
    soft = soft_solver.solve(noisy)
    np.testing.assert_allclose(hard[HANDLES], noisy, atol=1e-9)
    assert max_error(soft, EXAMPLES[1]) < 0.5 * max_error(hard, EXAMPLES[1])
    assert max_error(soft_solver.solve(EXAMPLES[1][HANDLES]), EXAMPLES[1]) < 1e-3 * SIZE


def test_baselines_hit_the_handles_and_linear_blend_recovers_blendshape_weights():
    targets = EXAMPLES[1][HANDLES]
    np.testing.assert_allclose(harmonic_deform(VERTICES, FACES, HANDLES, targets)[HANDLES], targets, atol=1e-9)
    mix = VERTICES + 0.3 * (EXAMPLES[2] - VERTICES) - 0.2 * (EXAMPLES[3] - VERTICES)
    blended, weights = linear_blend(EXAMPLES, HANDLES, mix[HANDLES])
    np.testing.assert_allclose(weights[2:], [0.3, -0.2], atol=1e-4)
    assert max_error(blended, mix) < 1e-4 * SIZE


def test_bad_inputs_raise_input_errors_that_say_what_to_fix():
    with pytest.raises(InputError, match="example 1 has 479 vertices, example 0 has 480"):
        MeshIK([VERTICES, VERTICES[:-1]], FACES, HANDLES)
    with pytest.raises(InputError, match=r"MeshIK handles: vertex ids \[480\] are outside"):
        MeshIK(EXAMPLES, FACES, [0, 480])
    with pytest.raises(InputError, match="MeshIK space"):
        MeshIK(EXAMPLES, FACES, HANDLES, space="quadratic")
    with pytest.raises(InputError, match="1 triangles have zero area"):
        MeshIK(EXAMPLES, np.vstack([FACES, [[0, 1, 1]]]), HANDLES)
    solver = MeshIK(EXAMPLES, FACES, HANDLES, space="linear")
    with pytest.raises(InputError, match=r"targets: has shape \(12, 3\).*\(13, 3\) positions, or \(13, 2\)"):
        solver.solve(np.zeros((12, 3)))
    with pytest.raises(InputError, match="NaN"):
        solver.solve(np.full((13, 3), np.nan))


def rig_like_examples():
    """Examples with the weaknesses of a real blendshape rig (the demo rig's cheekPuff, jawForward and
    jawLeft + jawRight = mouthLeft + mouthRight): one moves the handles in depth only, one moves a patch
    between handles, and two pairs move everything alike."""
    x, y = VERTICES[:, 0], VERTICES[:, 1]
    bump = np.exp(-((x - 0.6) ** 2 + (y - 0.5) ** 2) / 0.08)
    depth_only = VERTICES + np.column_stack([0 * x, 0 * x, 0.2 * bump])
    patch = VERTICES + np.column_stack([0.03 * np.exp(-((x - 0.85) ** 2 + (y - 0.3) ** 2) / 0.002), 0 * x, 0 * x])
    left = VERTICES + np.column_stack([0.08 * y * x, 0 * x, 0 * x])
    right = VERTICES + np.column_stack([0 * x, 0.06 * x * x, 0 * x])
    both = left + right - VERTICES
    return EXAMPLES + [depth_only, patch, left, right, both, both + (left - VERTICES) * 1e-7]


@pytest.mark.parametrize("space", ["linear", "nonlinear"])
@pytest.mark.parametrize("columns", [2, 3])
def test_weights_the_handles_cannot_tell_stay_bounded(space, columns):
    # Regression: on the demo rig the linear space with x,y targets put weights of 1e11 on such examples
    # (a singular Schur complement), and depth="blend" turned them into vertices 1e12 % of the face away.
    examples = rig_like_examples()
    heldout = VERTICES + 0.5 * (EXAMPLES[2] - VERTICES) + 0.7 * (examples[-3] - VERTICES)
    solver = MeshIK(examples, FACES, HANDLES, space=space)
    solved = solver.solve(heldout[HANDLES, :columns])
    assert np.abs(solver.weights).max() < 3
    flat = max_error(harmonic_deform(VERTICES, FACES, HANDLES, heldout[HANDLES, :columns]), heldout)
    assert max_error(solved, heldout) < 0.8 * flat
    if columns == 3:
        assert max_error(solved, heldout) < 0.01 * SIZE


def test_box_minimum_matches_a_general_bounded_optimizer():
    from scipy.optimize import minimize

    from talkmesh.meshik.solver import _box_minimum

    rng = np.random.default_rng(4)
    for _ in range(30):
        count = int(rng.integers(2, 30))
        factor = rng.normal(size=(count, count))
        matrix, right_side = factor @ factor.T + 1e-3 * np.eye(count), 3 * rng.normal(size=count)
        lower, upper = np.zeros(count), np.ones(count)
        lower[0], upper[0] = -np.inf, np.inf
        weights = _box_minimum(matrix, right_side, lower, upper, rng.uniform(-1, 2, count))
        reference = minimize(lambda w: 0.5 * w @ matrix @ w - right_side @ w, np.zeros(count),
                             jac=lambda w: matrix @ w - right_side, method="L-BFGS-B",
                             bounds=[(None, None)] + [(0, 1)] * (count - 1),
                             options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 10000})
        objective = 0.5 * weights @ matrix @ weights - right_side @ weights
        assert objective <= reference.fun + 1e-7 * abs(reference.fun) + 1e-9
        assert (weights[1:] >= 0).all() and (weights[1:] <= 1).all()


@pytest.mark.parametrize("space", ["linear", "nonlinear"])
def test_weight_bounds_keep_the_weights_in_their_box_and_change_nothing_inside_it(space):
    half_stretch = 0.5 * (EXAMPLES[3] - VERTICES) + VERTICES
    beyond = 2.0 * (EXAMPLES[3] - VERTICES) + VERTICES    # the stretch at twice its example
    free = MeshIK(EXAMPLES, FACES, HANDLES, space=space)
    loose = MeshIK(EXAMPLES, FACES, HANDLES, space=space, weight_bounds=(-0.5, 1))
    solved = free.solve(half_stretch[HANDLES, :2])
    assert (np.delete(free.weights, 0) > -0.5).all() and (free.weights <= 1).all()
    np.testing.assert_allclose(loose.solve(half_stretch[HANDLES, :2]), solved, atol=1e-9 * SIZE)
    bounded = MeshIK(EXAMPLES, FACES, HANDLES, space=space, weight_bounds=(0, 1))
    free.reset()
    free.solve(beyond[HANDLES])
    bounded.solve(beyond[HANDLES])
    assert free.weights[3] > 1.5
    others = np.delete(bounded.weights, 0)
    assert (others >= -1e-12).all() and (others <= 1 + 1e-12).all() and bounded.weights[3] == pytest.approx(1)


@pytest.mark.parametrize("bounds", [(0.2, 1), (-1, -0.5), (1, 1), ("a", 1), 5])
def test_weight_bounds_that_exclude_the_rest_pose_are_refused(bounds):
    with pytest.raises(InputError, match="weight_bounds"):
        MeshIK(EXAMPLES, FACES, HANDLES, weight_bounds=bounds)


@pytest.mark.parametrize("space", ["linear", "nonlinear"])
@pytest.mark.parametrize("columns", [3, 2])
def test_a_handle_of_weight_zero_is_free_and_other_factors_scale_its_pull(space, columns):
    targets = EXAMPLES[1][HANDLES, :columns].copy()
    targets[4] += [0.1, -0.05, 0.02][:columns]      # a target the tracker got wrong
    factors = np.ones(len(HANDLES))
    factors[4] = 0.0
    weighted = MeshIK(EXAMPLES, FACES, HANDLES, space=space, constraint_weight=1.0, handle_weights=factors)
    without = MeshIK(EXAMPLES, FACES, np.delete(HANDLES, 4), space=space, constraint_weight=1.0)
    np.testing.assert_allclose(weighted.solve(targets), without.solve(np.delete(targets, 4, axis=0)),
                               atol=1e-6 * SIZE)
    doubled = MeshIK(EXAMPLES, FACES, HANDLES, space=space, constraint_weight=2.0)
    scaled = MeshIK(EXAMPLES, FACES, HANDLES, space=space, constraint_weight=1.0,
                    handle_weights=np.full(len(HANDLES), 2.0))
    np.testing.assert_allclose(scaled.solve(targets), doubled.solve(targets), atol=1e-6 * SIZE)


@pytest.mark.parametrize("factors, weight, message", [
    (np.ones(12), 1.0, "13 finite factors"), (-np.ones(13), 1.0, ">= 0"), (np.zeros(13), 1.0, "not all 0"),
    (np.full(13, np.nan), 1.0, "finite"), (np.full(13, 0.5), None, "needs soft handles")])
def test_handle_weights_that_cannot_apply_are_refused(factors, weight, message):
    with pytest.raises(InputError, match=f"handle_weights.*{message}"):
        MeshIK(EXAMPLES, FACES, HANDLES, constraint_weight=weight, handle_weights=factors)
