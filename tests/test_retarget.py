"""Retargeting core: hand kinematics through the couplings, DexPilot's objective and its
auto-close projection, the orientation term, limits, filter, bounds and bad input."""
import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from star_msgs_py.errors import ContractError
from star_msgs_py.paths import config_path
from star_msgs_py.robot_description import hand_model_path, joint_couplings
from star_msgs_py.rotations import matrix_angle
from star_teleop.glove.model import GloveKinematics
from star_teleop.motions import MOTIONS, HandMotionGenerator
from star_teleop.retarget import dexpilot
from star_teleop.retarget.dexpilot import AutoCloseConfig, DexPilotTargets, vector_loss
from star_teleop.retarget.glitches import GlitchConfig, GlitchFilter
from star_teleop.retarget.hand_kinematics import FINGERS, HandKinematics
from star_teleop.retarget.keypoints import fingertip_poses, load_recorded, recorded_frames, wrist_frame
from star_teleop.retarget.solver import RetargetConfig, Retargeter
from star_teleop.teleop_config import load_teleop_config

# No wall-clock bound inside the tests: results must not depend on the machine's load.
UNBOUNDED = dict(max_solve_time_s=10.0)


@pytest.fixture(scope="module", params=["left", "right"])
def kin(request):
    return HandKinematics(request.param)


@pytest.fixture(scope="module")
def right():
    return HandKinematics("right")


def rotation_angle(a, b):
    return np.degrees(matrix_angle(a, b))


def test_passive_joints_follow_the_mjcf_couplings(kin):
    q = 0.5 * (kin.lower + kin.upper)
    full = kin.full_configuration(q)
    for c in joint_couplings(hand_model_path(kin.side)):
        passive = full[kin.model.idx_qs[kin.model.getJointId(c.passive)]]
        driver = full[kin.model.idx_qs[kin.model.getJointId(c.driver)]]
        assert passive == pytest.approx(c.offset + c.ratio * driver)


def test_jacobians_match_finite_differences_through_the_couplings(kin):
    rng = np.random.default_rng(3)
    q = rng.uniform(kin.lower, kin.upper)
    p, r, lin, ang = [a.copy() for a in kin.forward_with_jacobians(q)]
    eps = 1e-7
    for j in range(kin.num_joints):
        dq = np.zeros(kin.num_joints)
        dq[j] = eps
        p2, r2 = [a.copy() for a in kin.forward(q + dq)]
        np.testing.assert_allclose((p2 - p) / eps, lin[:, :, j], atol=2e-6)
        rel = np.einsum("kij,klj->kil", r2, r)                 # R2 R^T = I + [w eps]x
        omega = np.stack([rel[:, 2, 1], rel[:, 0, 2], rel[:, 1, 0]], axis=1) / eps
        np.testing.assert_allclose(omega, ang[:, :, j], atol=2e-6)


def test_urdf_and_mjcf_of_the_hand_agree_on_fingertip_poses(kin):
    urdf = pin.buildModelFromUrdf(str(config_path("robot", f"star_hand_{kin.side}.urdf")))
    data = urdf.createData()
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = rng.uniform(kin.lower, kin.upper)
        full = kin.full_configuration(q)
        q_urdf = np.zeros(urdf.nq)
        for j in range(1, kin.model.njoints):
            q_urdf[urdf.idx_qs[urdf.getJointId(kin.model.names[j])]] = full[kin.model.idx_qs[j]]
        pin.framesForwardKinematics(urdf, data, q_urdf)
        positions, rotations = kin.forward(q)
        for k, finger in enumerate(FINGERS):
            tip = data.oMf[urdf.getFrameId(f"{kin.side}_{finger}_tip")]
            np.testing.assert_allclose(tip.translation, positions[k], atol=1e-9)
            np.testing.assert_allclose(tip.rotation, rotations[k], atol=1e-9)


def test_dexpilot_vectors_are_finger_pairs_then_wrist_to_fingertip():
    tips = np.arange(15, dtype=float).reshape(5, 3)
    vectors = dexpilot.vectors(tips)
    assert vectors.shape == (15, 3)
    np.testing.assert_allclose(vectors[0], tips[0] - tips[1])        # thumb - index (S1)
    np.testing.assert_allclose(vectors[4], tips[1] - tips[2])        # index - middle (S2)
    np.testing.assert_allclose(vectors[10:], tips)                   # wrist (origin) to tips


def test_reproduces_robot_fingertips_within_2_mm(kin):
    """Human fingertips made by the robot's own FK along a smooth path through random
    configurations (60 Hz-like steps): every frame is reproduced within 2 mm."""
    rng = np.random.default_rng(0)
    keys = rng.uniform(kin.lower, kin.upper, (5, kin.num_joints))
    path = np.concatenate([np.linspace(keys[i], keys[i + 1], 40) for i in range(4)])
    retargeter = Retargeter(kin, RetargetConfig(**UNBOUNDED))
    retargeter.reset(path[0])
    worst = 0.0
    for q_true in path:
        target_p, target_r = [a.copy() for a in kin.forward(q_true)]
        q = retargeter.retarget(target_p, target_r)
        assert np.all(q >= kin.lower) and np.all(q <= kin.upper)
        worst = max(worst, np.linalg.norm(kin.forward(q)[0] - target_p, axis=1).max())
    assert worst < 0.002


def test_reaches_a_distant_pose_within_a_few_frames(right):
    rng = np.random.default_rng(1)
    for q_true in rng.uniform(right.lower, right.upper, (4, right.num_joints)):
        target = [a.copy() for a in right.forward(q_true)]
        retargeter = Retargeter(right, RetargetConfig(**UNBOUNDED))     # cold: neutral pose
        for _ in range(8):                                            # the hand held still
            q = retargeter.retarget(*target)
        assert np.linalg.norm(right.forward(q)[0] - target[0], axis=1).max() < 0.002


def near_pinch(kin, distance):
    """A robot configuration whose thumb and index fingertips are ``distance`` apart: the thumb
    placed on the index tip (grid search + coordinate refinement over the thumb's three joints
    and index_mcp, the others open), then the index opened until the gap is ``distance``."""
    low, high = kin.lower, kin.upper
    joints = [0, 1, 2, 6]                                     # thumb roll, yaw, mcp; index_mcp

    def gap(q):
        p, _ = kin.forward(q)
        return np.linalg.norm(p[0] - p[1])
    grid = [np.linspace(low[j], high[j], 9) for j in joints]
    candidates = np.zeros((9 ** 4, 10))
    candidates[:, joints] = np.stack(np.meshgrid(*grid, indexing="ij"), axis=-1).reshape(-1, 4)
    q = min(candidates, key=gap).copy()
    step = (high[joints] - low[joints]) / 9
    for _ in range(60):                                       # coordinate refinement
        for k, j in enumerate(joints):
            for delta in (step[k], -step[k]):
                trial = q.copy()
                trial[j] = np.clip(q[j] + delta, low[j], high[j])
                if gap(trial) < gap(q):
                    q = trial
        step = step * 0.8
    assert gap(q) < 0.004, f"the thumb cannot reach the index tip: {gap(q) * 1000:.1f} mm"
    for mcp in np.linspace(q[6], low[6], 400):
        q[6] = mcp
        if gap(q) >= distance:
            return q.copy()
    raise AssertionError("no near pinch found")


@pytest.mark.parametrize("enabled", [False, True])
def test_auto_close_snaps_a_near_pinch_shut_only_when_enabled(right, enabled):
    q_human = near_pinch(right, 0.020)
    human = [a.copy() for a in right.forward(q_human)]
    config = RetargetConfig(auto_close=AutoCloseConfig(enabled=enabled), **UNBOUNDED)
    retargeter = Retargeter(right, config)
    retargeter.reset(q_human)
    for _ in range(10):
        q = retargeter.retarget(*human)
    p, _ = right.forward(q)
    distance = np.linalg.norm(p[0] - p[1])
    if enabled:
        assert distance < 0.004, "auto-close must pull the pinch shut"
        assert retargeter.dexpilot.projected[0]
    else:
        assert abs(distance - 0.020) < 0.002, "without auto-close the 2 cm gap is kept"
        assert not retargeter.dexpilot.projected.any()


def test_auto_close_releases_beyond_the_escape_distance():
    targets = dexpilot.DexPilotTargets(auto_close=AutoCloseConfig(enabled=True))
    tips = np.zeros((5, 3))
    tips[:, 2] = 0.15
    tips[:, 1] = [0.0, 0.5, 1.0, 1.5, 2.0]          # fingers far apart
    for thumb_index, expected in ((0.025, True), (0.04, True), (0.06, False)):
        tips[1] = tips[0] + [0.0, thumb_index, 0.0]
        _, weights = targets.update(tips)
        assert targets.projected[0] == expected, thumb_index
        assert weights[0] == (200.0 if expected else 1.0)


def test_orientation_term_lowers_thumb_orientation_error_on_tilted_thumb_inputs(right):
    glove = GloveKinematics("right")
    frames = [glove.fingertips(a) for a in
              HandMotionGenerator(glove).motion("tilted_thumb_pinch", 2.0, 30.0).angles]
    errors = {}
    for weight in (0.0, 0.1):     # the term itself, ungated (see the gate's test below)
        retargeter = Retargeter(right, RetargetConfig(orientation_weights={"thumb": weight},
                                                      orientation_price=None, **UNBOUNDED))
        errors[weight] = np.mean([rotation_angle(right.forward(retargeter.retarget(p, r))[1][0], r[0])
                                  for p, r in frames])
    # By position alone the robot thumb stays opposed, about 30 deg from the supinated human
    # thumb; the orientation term must turn it most of the way.
    assert errors[0.1] < 0.5 * errors[0.0], errors
    assert errors[0.1] < 12.0, errors


@pytest.mark.parametrize("side", ["left", "right"])
def test_a_human_pinch_becomes_an_opposed_robot_pinch(side):
    """The glove's pinch, held, retargeted with the deployed settings (auto-close off): the robot
    thumb and index tips close to a pinch, the thumb pad turned to the index pad as the human's."""
    kin, glove = HandKinematics(side), GloveKinematics(side)
    p, r = [a.copy() for a in glove.fingertips(HandMotionGenerator(glove).keypose("pinch"))]
    retargeter = Retargeter(kin, dataclasses.replace(load_teleop_config().retarget, **UNBOUNDED))
    for _ in range(20):
        q = retargeter.retarget(p, r)
    robot_p, robot_r = kin.forward(q)
    assert np.linalg.norm(robot_p[0] - robot_p[1]) < 0.004
    assert rotation_angle(robot_r[0], r[0]) < 10.0
    thumb_roll = kin.joint_names.index(f"{side}_thumb_cmc_roll")
    assert q[thumb_roll] > 1.3, "the thumb is in opposition, in front of the palm"


def test_unreachable_targets_stay_within_joint_limits(right):
    retargeter = Retargeter(right, RetargetConfig(**UNBOUNDED))
    tips = np.tile([0.3, 0.0, -0.2], (5, 1))        # behind the wrist, far out of reach
    for _ in range(5):
        q = retargeter.retarget(tips)
        assert np.all(q >= right.lower) and np.all(q <= right.upper)
        assert np.isfinite(retargeter.report.cost)


def test_iterations_are_bounded(right):
    retargeter = Retargeter(right, RetargetConfig(max_iterations=2, cold_start_iterations=3,
                                                  **UNBOUNDED))
    p, r = [a.copy() for a in right.forward(right.upper * 0.9)]
    retargeter.retarget(p, r)
    assert retargeter.report.cold and retargeter.report.iterations <= 3
    p, r = [a.copy() for a in right.forward(right.upper * 0.8)]
    retargeter.retarget(p, r)
    assert not retargeter.report.cold and retargeter.report.iterations <= 2


def test_low_pass_filter_smooths_the_output(right):
    off = GlitchConfig(enabled=False)            # the step below is a jump on purpose
    plain = Retargeter(right, RetargetConfig(glitches=off, **UNBOUNDED))
    smooth = Retargeter(right, RetargetConfig(low_pass_alpha=0.25, glitches=off, **UNBOUNDED))
    start = [a.copy() for a in right.forward(right.neutral)]
    for r in (plain, smooth):
        r.retarget(*start)
    target = [a.copy() for a in right.forward(right.neutral + 0.2)]
    q_plain, q_smooth = plain.retarget(*target), smooth.retarget(*target)
    step_plain = q_plain - right.neutral
    np.testing.assert_allclose(q_smooth - right.neutral, 0.25 * (smooth.q - right.neutral), atol=1e-9)
    assert np.abs(q_smooth - right.neutral).max() < np.abs(step_plain).max()


def test_nan_or_misshaped_input_is_rejected_and_changes_nothing(right):
    retargeter = Retargeter(right)
    p, r = [a.copy() for a in right.forward(right.neutral)]
    q_before = retargeter.q.copy()
    bad = p.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ContractError, match="NaN"):
        retargeter.retarget(bad, r)
    with pytest.raises(ContractError, match="shape"):
        retargeter.retarget(p[:4], r)
    np.testing.assert_array_equal(retargeter.q, q_before)


def test_config_rejects_unknown_fingers_and_bad_values():
    with pytest.raises(ValueError, match="unknown fingers"):
        RetargetConfig(orientation_weights={"pinky": 1.0})
    with pytest.raises(ValueError, match="low_pass_alpha"):
        RetargetConfig(low_pass_alpha=0.0)
    with pytest.raises(ValueError, match="orientation_price"):
        RetargetConfig(orientation_price=-0.01)
    with pytest.raises(ValueError, match="escape_dist"):
        AutoCloseConfig(project_dist=0.06, escape_dist=0.05)


# -- real-motion robustness: cold start, the orientation's price in position, glitches ----------
def motion_frames(side, motion, seconds=3.0, seed=1):
    glove = GloveKinematics(side)
    return [glove.fingertips(a) for a in
            HandMotionGenerator(glove, seed=seed).motion(motion, seconds, 60.0).angles]


def deployed(**overrides):
    return dataclasses.replace(load_teleop_config().retarget, **UNBOUNDED, **overrides)


def loss_of(kin, q, positions):
    config = load_teleop_config().retarget
    targets, weights = DexPilotTargets(config.vector_weights, config.auto_close).update(positions)
    return vector_loss(kin.forward(q)[0], targets, weights, config.huber_delta)


@pytest.mark.parametrize("motion", MOTIONS)
def test_the_first_frame_after_a_reset_converges_from_any_start_pose(right, motion):
    """Engaging mid-motion (frame 1 s in): the first solve reaches the loss that many warm frames
    reach, from the neutral pose, both limit corners and random poses (it used to leave the thumb
    on its thumb_mcp limit for the next frames)."""
    positions, rotations = motion_frames("right", motion)[60]
    reference = Retargeter(right, deployed(max_iterations=200))
    for _ in range(30):
        q_ref = reference.retarget(positions, rotations)
    best = loss_of(right, q_ref, positions)
    rng = np.random.default_rng(3)
    starts = [None, right.lower, right.upper, *rng.uniform(right.lower, right.upper, (3, 10))]
    for start in starts:
        retargeter = Retargeter(right, deployed(cold_start_time_s=10.0))
        retargeter.reset(start)
        q = retargeter.retarget(positions, rotations)
        assert retargeter.report.cold
        # Within 10 %: cold, the orientation weighs in full first (it picks the basin).
        loss = loss_of(right, q, positions)
        assert loss <= best * 1.10, (start, loss, best)


def fingertip_and_thumb_errors(kin, frames, config):
    retargeter = Retargeter(kin, config)
    tip, thumb = [], []
    for p, r in frames:
        robot_p, robot_r = kin.forward(retargeter.retarget(p, r))
        tip.append(np.linalg.norm(robot_p - p, axis=1).mean())
        thumb.append(rotation_angle(robot_r[0], r[0]))
    return float(np.mean(tip)), float(np.mean(thumb))


@pytest.mark.parametrize("motion", MOTIONS)
def test_orientation_costs_at_most_10_percent_fingertip_error_and_keeps_most_of_its_gain(right, motion):
    frames = motion_frames("right", motion)
    tip_position_only, thumb_position_only = fingertip_and_thumb_errors(
        right, frames, deployed(orientation_weights={}))
    tip, thumb = fingertip_and_thumb_errors(right, frames, deployed())
    _, thumb_unbounded = fingertip_and_thumb_errors(right, frames, deployed(orientation_price=None))
    assert tip <= 1.10 * tip_position_only, (tip, tip_position_only)
    gain, unbounded_gain = thumb_position_only - thumb, thumb_position_only - thumb_unbounded
    assert gain > 0.5 * unbounded_gain > 1.0, (thumb, thumb_position_only, thumb_unbounded)


def test_an_unreachable_thumb_direction_gives_up_the_direction_not_the_tip(right):
    """The human thumb pointing across the palm (its frame turned 90 deg about the pad normal):
    the 3-joint thumb cannot match tip and direction; ungated, the tip moves away."""
    frames = motion_frames("right", "pinch", seconds=1.0)
    about_x = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])   # the pad normal
    across = []
    for p, r in frames:
        r = r.copy()
        r[0] = r[0] @ about_x
        across.append((p, r))
    tip_position_only, _ = fingertip_and_thumb_errors(right, across,
                                                      deployed(orientation_weights={}))
    tip_gated, _ = fingertip_and_thumb_errors(right, across, deployed())
    tip_ungated, _ = fingertip_and_thumb_errors(right, across, deployed(orientation_price=None))
    assert tip_gated <= 1.10 * tip_position_only, (tip_gated, tip_position_only)
    assert tip_ungated > 1.3 * tip_position_only, (tip_ungated, tip_position_only)


def test_glitch_filter_holds_a_one_frame_outlier_and_follows_a_real_move_at_bounded_speed():
    f = GlitchFilter(GlitchConfig(max_jump_m=0.02, max_held_frames=1))
    base = np.zeros((5, 3))
    out, _, jumped = f.filter(base)
    assert not jumped.any()
    glitch = base.copy()
    glitch[1, 0] = 0.06                                   # the index jumps 60 mm for one frame
    out, _, jumped = f.filter(glitch)
    assert list(jumped) == [False, True, False, False, False] and out[1, 0] == 0.0
    assert f.largest_jump_m == pytest.approx(0.06)
    out, _, jumped = f.filter(base + 0.001)               # back: accepted
    assert not jumped.any() and out[1, 0] == pytest.approx(0.001)
    moved = base + [0.051, 0.0, 0.0]                      # a real move of 50 mm
    assert f.filter(moved)[0][0, 0] == pytest.approx(0.001)           # held a frame
    out, _, jumped = f.filter(moved)                      # confirmed: followed 20 mm a frame
    assert jumped.all() and out[:, 0] == pytest.approx(0.021, abs=1e-3)
    assert f.filter(moved)[0][0, 0] == pytest.approx(0.041, abs=1e-3)
    out, _, jumped = f.filter(moved)                      # caught up: taken as it comes
    assert not jumped.any() and out[0, 0] == pytest.approx(0.051)
    outputs = [0.051] + [f.filter(base + [(-1) ** k * 0.3, 0, 0])[0][0, 0]   # never confirmed
                         for k in range(4)]
    assert np.abs(np.diff(outputs)).max() == pytest.approx(0.02)   # never more a frame
    assert f.jump_frames == 8


def test_tracking_glitches_do_not_swing_the_joints(right):
    """One frame in eleven of a motion with a fingertip displaced 25-85 mm (real tracking streams
    jump like that; 20 mm is the threshold): with the filter the output stays near the clean
    motion's; without, joints swing."""
    frames = motion_frames("right", "finger_wiggle")
    rng = np.random.default_rng(5)
    glitched = []
    for k, (p, r) in enumerate(frames):
        p = p.copy()
        if k % 11 == 5:
            finger = rng.integers(5)
            direction = rng.normal(size=3)
            p[finger] += rng.uniform(0.025, 0.085) * direction / np.linalg.norm(direction)
        glitched.append((p, r))

    def outputs(frames, config):
        retargeter = Retargeter(right, config)
        return np.array([retargeter.retarget(p, r) for p, r in frames]), retargeter

    clean, _ = outputs(frames, deployed())
    filtered, retargeter = outputs(glitched, deployed())
    unfiltered, _ = outputs(glitched, deployed(glitches=GlitchConfig(enabled=False)))
    held_back = np.abs(filtered - clean).max()          # a glitched finger lags one frame at most
    swung = np.abs(unfiltered - clean).max()
    assert held_back < 0.15 and swung > 0.3, (held_back, swung)
    assert retargeter.glitches.jump_frames >= len(frames) // 11 - 2


# -- recorded human motion (config/motions: a real hand tracked by MediaPipe, glitches and all) --
@pytest.fixture(scope="module")
def recorded():
    return recorded_frames()[0]


def test_keypoints_give_the_glove_frame_conventions():
    keypoints, rate = load_recorded()
    assert keypoints.shape[1:] == (21, 3) and rate == 30.0
    rng = np.random.default_rng(0)
    turn = pin.exp3(rng.normal(size=3))
    moved = keypoints[200] @ turn.T + [0.3, -0.1, 0.9]      # the same hand anywhere in space
    assert np.allclose(wrist_frame(moved, "right"), keypoints[200], atol=1e-9)
    mirrored = keypoints[200] * [1.0, -1.0, 1.0]            # a left hand: its thumb towards -y
    assert np.allclose(wrist_frame(mirrored @ turn.T, "left"), mirrored, atol=1e-9)
    positions, rotations = fingertip_poses(keypoints[200])
    assert np.allclose(positions, keypoints[200][[4, 8, 12, 16, 20]])
    assert np.allclose(rotations @ rotations.transpose(0, 2, 1), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(rotations), 1.0)
    # z along the distal segment; x (the pad normal) on the side the finger bends towards.
    index = keypoints[200][5:9]
    assert np.allclose(rotations[1][:, 2], (index[3] - index[2]) / np.linalg.norm(index[3] - index[2]))
    assert rotations[1][:, 0] @ (index[0] - index[1]) > 0   # flexed: the pad faces back to the knuckle
    with pytest.raises(ContractError):
        fingertip_poses(np.full((21, 3), np.nan))
    with pytest.raises(ContractError):
        wrist_frame(np.zeros((20, 3)), "right")


def test_recorded_motion_first_frame_after_a_reset_converges_from_any_start_pose(right, recorded):
    rng = np.random.default_rng(4)
    for frame in (100, 300, 500):
        positions, rotations = recorded[frame]
        reference = Retargeter(right, deployed(max_iterations=200))
        for _ in range(30):
            q_ref = reference.retarget(positions, rotations)
        best = loss_of(right, q_ref, positions)
        for start in [None, right.lower, right.upper, *rng.uniform(right.lower, right.upper, (2, 10))]:
            retargeter = Retargeter(right, deployed(cold_start_time_s=10.0))
            retargeter.reset(start)
            loss = loss_of(right, retargeter.retarget(positions, rotations), positions)
            assert loss <= best * 1.10, (frame, start, loss, best)


@pytest.mark.parametrize("half", [slice(0, 310), slice(310, None)])
def test_recorded_motion_orientation_costs_at_most_10_percent_fingertip_error(right, recorded, half):
    """On real motion the robot matches the tracked hand less well (fingertips 13 mm off on
    average, the thumb's direction ~50 deg; ungated the orientation would turn the thumb ~26 deg
    closer for 16 % more fingertip error): bounded in price, it keeps most of that turn."""
    frames = recorded[half]
    tip_position_only, thumb_position_only = fingertip_and_thumb_errors(
        right, frames, deployed(orientation_weights={}))
    tip, thumb = fingertip_and_thumb_errors(right, frames, deployed())
    _, thumb_unbounded = fingertip_and_thumb_errors(right, frames, deployed(orientation_price=None))
    assert tip <= 1.10 * tip_position_only, (tip, tip_position_only)
    gain, unbounded_gain = thumb_position_only - thumb, thumb_position_only - thumb_unbounded
    assert gain > 0.5 * unbounded_gain > 5.0, (thumb, thumb_position_only, thumb_unbounded)


def test_recorded_motion_jumps_do_not_jump_the_joints(right, recorded):
    """The recording's fingertips jump 20-85 mm in a frame about once in eleven frames: the
    input filter and the temporal term keep every joint within 0.5 rad of the frame before;
    without them (dex-retargeting's temporal weight, no filter) joints jump further."""
    def largest_step(config):
        retargeter = Retargeter(right, config)
        q = np.array([retargeter.retarget(p, r) for p, r in recorded])
        return float(np.abs(np.diff(q, axis=0)).max()), retargeter

    step, retargeter = largest_step(deployed())
    unfiltered, _ = largest_step(deployed(temporal_weight=4e-3,
                                          glitches=GlitchConfig(enabled=False)))
    assert step < 0.5 < unfiltered, (step, unfiltered)
    assert retargeter.glitches.jump_frames >= len(recorded) // 20
