"""Arm clutch (tracker -> end-effector command), paddle logic and the teleop config file."""
import numpy as np
import pytest

from star_msgs_py import rotations
from star_msgs_py.errors import ContractError
from star_teleop.arm_teleop import ArmClutch, ArmConfig, ArmStatus, compose
from star_teleop.paddle import Paddle, PaddleConfig
from star_teleop.teleop_config import load_teleop_config


def pose(xyz, angle_z=0.0):
    return np.array([*xyz, 0.0, 0.0, np.sin(angle_z / 2), np.cos(angle_z / 2)])


EE = pose([0.40, -0.20, 0.90], 0.3)


def test_engage_captures_the_offset_so_the_arm_does_not_jump():
    clutch = ArmClutch()
    assert clutch.update(True, pose([1.0, 2.0, 1.5], 1.0), None) is None     # no ee pose yet
    assert clutch.status is ArmStatus.WAITING
    command = clutch.update(True, pose([1.0, 2.0, 1.5], 1.0), EE)
    assert np.linalg.norm(command[:3] - EE[:3]) < 1e-3
    assert rotations.angle_between(command[3:], EE[3:]) < 1e-6
    assert clutch.status is ArmStatus.ENGAGED


def test_following_applies_the_tracker_displacement_in_the_base_frame():
    calibration = pose([0.1, 0.0, -0.5], np.pi / 2)         # tracker world turned 90 deg
    clutch = ArmClutch(ArmConfig(tracker_world_in_base=calibration, translation_scale=0.5))
    clutch.update(True, pose([1.0, 2.0, 1.5]), EE)
    command = clutch.update(True, pose([1.1, 2.0, 1.5], 0.2), EE)
    # +0.1 m along the tracker world's x is +0.1 m along base y; scaled by 0.5.
    np.testing.assert_allclose(command[:3], EE[:3] + [0.0, 0.05, 0.0], atol=1e-12)
    turned = rotations.multiply(pose([0, 0, 0], 0.2)[3:], EE[3:])
    assert rotations.angle_between(command[3:], turned) < 1e-6
    assert clutch.status is ArmStatus.FOLLOWING


def test_disengage_holds_and_reengaging_does_not_jump():
    clutch = ArmClutch()
    clutch.update(True, pose([0, 0, 0]), EE)
    held = clutch.update(True, pose([0.05, 0, 0]), EE)
    for tracker in (pose([0.3, 0.2, 0.1]), None):
        np.testing.assert_array_equal(clutch.update(False, tracker, EE), held)
        assert clutch.status is ArmStatus.HOLDING
    # The robot meanwhile sits at the held command; re-engaging starts there.
    again = clutch.update(True, pose([0.3, 0.2, 0.1], 0.5), held)
    assert np.linalg.norm(again[:3] - held[:3]) < 1e-3
    # A stale tracker while engaged holds too.
    np.testing.assert_array_equal(clutch.update(True, None, held), again)


def test_compose_and_bad_poses():
    a, b = pose([1, 0, 0], np.pi / 2), pose([1, 0, 0])
    np.testing.assert_allclose(compose(a, b)[:3], [1, 1, 0], atol=1e-12)
    with pytest.raises(ContractError):
        ArmConfig(tracker_world_in_base=np.array([0, 0, 0, 0, 0, 0, 0.0]))
    with pytest.raises(ContractError):
        ArmConfig(tracker_world_in_base=np.full(7, np.nan))


def test_paddle_acts_on_presses_only():
    paddle = Paddle()
    assert paddle.update([1, 0, 0, 0, 0]) == []                # held at start-up: ignored
    assert not paddle.engaged
    assert paddle.update([0, 0, 0, 0, 0]) == []
    assert paddle.update([1, 0, 0, 0, 0]) == ["engage"] and paddle.arms_active
    assert paddle.update([1, 1, 0, 0, 0]) == ["clutch"] and not paddle.arms_active
    assert paddle.update([0, 0, 0, 0, 0]) == ["unclutch"] and paddle.arms_active
    assert paddle.update([0, 0, 1, 0, 0]) == ["start_episode"]
    assert paddle.update([0, 0, 1, 0, 0]) == []                # still held: no repeat
    assert paddle.update([1, 0, 0, 1, 1]) == ["disengage", "stop_episode", "discard_episode"]
    assert not paddle.engaged


def test_paddle_rejects_short_joy_arrays_and_bad_maps():
    paddle = Paddle(PaddleConfig(buttons={"engage": 5, "clutch": 1, "start_episode": 2,
                                          "stop_episode": 3, "discard_episode": 4}))
    with pytest.raises(ContractError, match="needs 6"):
        paddle.update([0, 0, 0])
    with pytest.raises(ValueError, match="share a button"):
        PaddleConfig(buttons={"engage": 0, "clutch": 0, "start_episode": 2, "stop_episode": 3,
                              "discard_episode": 4})
    with pytest.raises(ValueError, match="missing"):
        PaddleConfig(buttons={"engage": 0})


def test_teleop_config_loads_and_rejects_typos(tmp_path):
    config = load_teleop_config()
    assert not config.retarget.auto_close.enabled, "the paper disables auto-close"
    assert config.retarget.orientation_weights["thumb"] > 0
    assert config.node.glove_timeout_s == pytest.approx(0.1)
    bad = tmp_path / "teleop.yaml"
    bad.write_text("retarget:\n  huber_delt: 0.03\n")
    with pytest.raises(ValueError, match="huber_delt"):
        load_teleop_config(bad)


def test_star_teleop_does_not_import_torch():
    """A collection rig stays light: the teleop node and its core never pull in PyTorch."""
    import subprocess
    import sys

    code = ("import sys, star_teleop.glove_node, star_teleop.replay_node, star_teleop.motions; "
            "sys.exit(int('torch' in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0
