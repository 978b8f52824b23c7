"""The generated hand MJCF: current, loadable by MuJoCo and pinocchio, FK agreement, mirroring,
couplings, and the canonical taxel order of its touch sensors."""
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from star_msgs_py.contract import hand_joint_names
from star_msgs_py.robot_description import hand_model_path, joint_couplings
from star_msgs_py.taxels import default_layout
from star_sim_bridge.description import generate


def test_committed_description_is_current():
    assert generate.main(["--check"]) == 0


@pytest.fixture(scope="module", params=["left", "right"])
def hand(request):
    path = hand_model_path(request.param)
    return request.param, path, mujoco.MjModel.from_xml_path(str(path))


def joint_names(model):
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]


def test_hand_has_16_joints_10_actuated_6_coupled(hand):
    side, path, model = hand
    assert model.njnt == 16 and model.nu == 10 and model.neq == 6
    actuated = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[a, 0])
                for a in range(model.nu)]
    assert actuated == hand_joint_names(side)
    couplings = joint_couplings(path)
    assert len(couplings) == 6
    assert {c.driver for c in couplings} <= set(actuated)
    assert not {c.passive for c in couplings} & set(actuated)


def test_touch_sensors_are_the_canonical_taxels(hand):
    side, _, model = hand
    assert model.nsensor == 268
    layout = default_layout()
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, s) for s in range(268)]
    assert names == [f"{side}_taxel_{i:03d}" for i in range(268)]
    # Every taxel site sits on the link its region names.
    for i in (0, 111, 112, 130, 200, 267):
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, names[i])
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.site_bodyid[site])
        assert body == f"{side}_{layout.regions[layout.taxel_region[i]].link}"


def test_pinocchio_and_mujoco_agree_on_forward_kinematics(hand):
    side, path, model = hand
    data = mujoco.MjData(model)
    pmodel = pin.buildModelFromMJCF(str(path))
    pdata = pmodel.createData()
    rng = np.random.default_rng(5)
    names = joint_names(model)
    worst = 0.0
    for _ in range(25):
        q = np.array([rng.uniform(*model.jnt_range[j]) for j in range(model.njnt)])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        qp = np.zeros(pmodel.nq)
        for j, name in enumerate(names):
            qp[pmodel.idx_qs[pmodel.getJointId(name)]] = q[j]
        pin.framesForwardKinematics(pmodel, pdata, qp)
        for s in range(model.nsite):
            frame = pmodel.getFrameId(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, s))
            worst = max(worst, np.abs(pdata.oMf[frame].translation - data.site_xpos[s]).max())
    assert worst <= 1e-6


def test_left_hand_is_the_mirror_of_the_right():
    right = mujoco.MjModel.from_xml_path(str(hand_model_path("right")))
    left = mujoco.MjModel.from_xml_path(str(hand_model_path("left")))
    dr, dl = mujoco.MjData(right), mujoco.MjData(left)
    q = np.array([np.mean(r) for r in right.jnt_range])
    dr.qpos[:] = dl.qpos[:] = q
    mujoco.mj_kinematics(right, dr)
    mujoco.mj_kinematics(left, dl)
    np.testing.assert_allclose(dl.site_xpos * [1, -1, 1], dr.site_xpos, atol=1e-12)


def test_flexion_closes_toward_the_palm_side(hand):
    side, _, model = hand
    data = mujoco.MjData(model)
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_index_tip")
    mujoco.mj_kinematics(model, data)
    open_tip = data.site_xpos[tip].copy()
    data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                   f"{side}_index_mcp")]] = 1.0
    mujoco.mj_kinematics(model, data)
    assert data.site_xpos[tip][0] > open_tip[0] + 0.03  # +x is out of the palm
