"""Skeleton-glove model: generated URDFs current, frame conventions, fingertip adjustment and
scale, mirroring; generated human motions and sessions."""
import numpy as np
import pytest

from star_msgs_py.errors import ContractError
from star_msgs_py.rotations import matrix_angle
from star_teleop.glove import urdf as glove_urdf
from star_teleop.glove.model import GloveConfig, GloveKinematics
from star_teleop.motions import MOTIONS, TILT_RAD, HandMotionGenerator, teleop_session, tracker_path
from star_teleop.retarget.hand_kinematics import HandKinematics


@pytest.fixture(scope="module")
def gloves():
    return {side: GloveKinematics(side) for side in ("left", "right")}


def test_committed_glove_urdfs_are_current():
    assert glove_urdf.main(["--check"]) == 0


def test_flat_hand_frames_follow_the_robot_hand_convention(gloves):
    glove = gloves["right"]
    assert glove.num_joints == 21
    positions, rotations = glove.fingertips(np.zeros(glove.num_joints))
    for k in range(1, 5):                                     # fingers straight along +z
        np.testing.assert_allclose(rotations[k], np.eye(3), atol=1e-12)
        assert positions[k][2] > 0.15
    np.testing.assert_allclose(rotations[0][:, 2], [0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-8)
    # The thumb lies pronated, as a human thumb does: its pad faces the index side, in the palm
    # plane, like the robot thumb's at rest (their rest directions differ by 7 degrees).
    np.testing.assert_allclose(rotations[0][:, 0], [0, -np.sqrt(0.5), np.sqrt(0.5)], atol=1e-8)
    robot_rest = HandKinematics("right").forward(np.zeros(10))[1][0]
    assert np.degrees(matrix_angle(robot_rest, rotations[0])) < 10
    assert positions[0][1] > positions[1][1]                  # thumb on the +y side (right hand)


def test_flexion_closes_toward_the_palm_side(gloves):
    glove = gloves["right"]
    q = np.zeros(glove.num_joints)
    open_tip = glove.fingertips(q)[0][1]
    q[glove.joint_names.index("right_glove_index_mcp")] = 1.0
    assert glove.fingertips(q)[0][1][0] > open_tip[0] + 0.03


def test_thumb_joints_move_as_a_human_thumb(gloves):
    """Palmar abduction lifts the thumb out of the palm (+x), CMC flexion swings it across the
    palm (-y), MCP flexion curls it toward its pad, rotation pronates it: the pad turns from the
    index side toward -x, where it faces the finger pads once the thumb is in front of the palm."""
    glove = gloves["right"]
    rest_p, rest_r = [a[0].copy() for a in glove.fingertips(np.zeros(glove.num_joints))]

    def moved(joint, angle=0.4):
        q = np.zeros(glove.num_joints)
        q[glove.joint_names.index(f"right_glove_thumb_{joint}")] = angle
        p, r = glove.fingertips(q)
        return p[0] - rest_p, r[0]
    assert moved("cmc_abduction")[0][0] > 0.02
    assert moved("cmc_flexion")[0][1] < -0.02
    assert moved("mcp")[0] @ rest_r[:, 0] > 0.01
    assert moved("cmc_rotation")[1][:, 0][0] < -0.3           # pad normal turned toward -x


def test_left_glove_mirrors_the_right(gloves):
    q = np.random.default_rng(0).uniform(gloves["right"].lower, gloves["right"].upper)
    pr, rr = gloves["right"].fingertips(q)
    pl, rl = gloves["left"].fingertips(q)
    mirror = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(pl, pr @ mirror, atol=1e-12)
    np.testing.assert_allclose(rl, mirror @ rr @ mirror, atol=1e-12)


def test_fingertip_offsets_and_scale_adjust_the_glove_to_the_robot(gloves):
    offset = (0.004, -0.002, -0.006)
    adjusted = GloveKinematics("right", GloveConfig(fingertip_offsets={"index": offset},
                                                    scale={"right": 0.9, "left": 1.0}))
    q = np.random.default_rng(1).uniform(adjusted.lower, adjusted.upper)
    p, r = gloves["right"].fingertips(q)
    pa, ra = adjusted.fingertips(q)
    np.testing.assert_allclose(ra, r)
    expected = p.copy()
    expected[1] += r[1] @ np.array(offset)
    np.testing.assert_allclose(pa, 0.9 * expected, atol=1e-12)


def test_bad_angles_and_config_are_rejected(gloves):
    glove = gloves["right"]
    with pytest.raises(ContractError, match="shape"):
        glove.fingertips(np.zeros(5))
    q = np.zeros(glove.num_joints)
    q[3] = np.inf
    with pytest.raises(ContractError, match="NaN or inf"):
        glove.fingertips(q)
    with pytest.raises(ValueError, match="unknown fingers"):
        GloveConfig(fingertip_offsets={"pinky": (0, 0, 0)})
    with pytest.raises(ValueError, match="scale"):
        GloveConfig(scale={"left": 0.0, "right": 1.0})


def test_motions_are_deterministic_smooth_and_within_the_glove_limits(gloves):
    glove = gloves["left"]
    for name in MOTIONS:
        motion = HandMotionGenerator(glove, seed=7).motion(name, 2.0, 60.0)
        again = HandMotionGenerator(glove, seed=7).motion(name, 2.0, 60.0)
        np.testing.assert_array_equal(motion.angles, again.angles)
        assert motion.angles.shape == (120, glove.num_joints)
        assert np.all(motion.angles >= glove.lower) and np.all(motion.angles <= glove.upper)
        assert np.abs(np.diff(motion.angles, axis=0)).max() < 0.12       # < 7 rad/s at 60 Hz
    noisy = HandMotionGenerator(glove, seed=8).motion("pinch", 2.0, 60.0).angles
    assert not np.array_equal(noisy, motion.angles)


def test_pinches_meet_and_the_tilted_thumb_is_rolled(gloves):
    glove = gloves["right"]
    generator = HandMotionGenerator(glove)
    pinch, tilted = generator.keypose("pinch"), generator.keypose("tilted_thumb_pinch")
    rotations = {}
    for name, q in (("pinch", pinch), ("tilted", tilted)):
        p, r = glove.fingertips(q)
        assert np.linalg.norm(p[0] - p[1]) < 0.003, name
        rotations[name] = r[0]
    angle = matrix_angle(rotations["pinch"], rotations["tilted"])
    assert angle > 0.5 * TILT_RAD
    p, _ = glove.fingertips(generator.keypose("pinch", gap=0.02))
    assert abs(np.linalg.norm(p[0] - p[1]) - 0.02) < 0.002
    p, _ = glove.fingertips(generator.keypose("power_grasp"))
    assert np.all(p[1:, 0] > 0.025) and np.all(p[1:, 2] < 0.09)   # curled in front of the palm


def test_session_has_every_stream_and_one_engage_press(gloves):
    samples = teleop_session(gloves, duration_s=2.0, rate_hz=30.0)
    streams = {s.stream for s in samples}
    assert streams == {"glove/left", "glove/right", "tracker/left", "tracker/right", "paddle"}
    times = [s.time_s for s in samples]
    assert times == sorted(times)
    presses = [s.time_s for s in samples if s.stream == "paddle" and s.values[0]]
    assert presses and min(presses) > 0.0                     # pressed after the first message
    poses = tracker_path("left", np.linspace(0, 2, 5))
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0)
