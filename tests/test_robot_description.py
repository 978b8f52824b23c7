"""The generated robot MJCF: structure of the paper's robot, cameras, plausible inertia, mirror
symmetry, the per-taxel skin, and pinocchio/MuJoCo forward-kinematics agreement."""
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from star_msgs_py.contract import CAMERAS, SIDES, hand_frame, hand_joint_names
from star_msgs_py.robot_description import robot_model_path
from star_sim_bridge.description.robot import arm_joint_names, camera_site


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(robot_model_path()))


def name(model, kind, index):
    return mujoco.mj_id2name(model, kind, index)


def test_joint_groups_of_the_paper(model):
    joints = {name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)}
    groups = {"base": {"base_x", "base_y", "base_yaw"},
              "legs": {"leg_ankle_pitch", "leg_knee_pitch"},
              "waist": {"waist_pitch", "waist_roll", "waist_yaw"},
              "head": {"head_yaw", "head_pitch", "head_roll"}}
    for side in SIDES:
        groups[f"{side} arm"] = set(arm_joint_names(side))
        groups[f"{side} hand"] = {j for j in joints if j.startswith(f"{side}_")} - groups[f"{side} arm"]
    sizes = {group: len(members) for group, members in groups.items()}
    assert sizes == {"base": 3, "legs": 2, "waist": 3, "head": 3, "left arm": 7, "right arm": 7,
                     "left hand": 16, "right hand": 16}
    assert set().union(*groups.values()) == joints
    actuated = [name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[a, 0])
                for a in range(model.nu)]
    for side in SIDES:
        assert set(hand_joint_names(side)) <= set(actuated)
        assert set(arm_joint_names(side)) <= set(actuated)
    assert model.neq == 12   # 6 passive hand joints per hand, coupled by joint equalities
    assert model.nu == 3 + 2 + 3 + 3 + 2 * 7 + 2 * 10


def test_touch_sensors_in_canonical_order_with_one_skin_geom_each(model):
    assert model.nsensor == 536
    for k, side in enumerate(SIDES):
        names = [name(model, mujoco.mjtObj.mjOBJ_SENSOR, 268 * k + i) for i in range(268)]
        assert names == [f"{side}_taxel_{i:03d}" for i in range(268)]
    for i in (0, 150, 267):
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"right_taxel_{i:03d}")
        geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"right_taxel_{i:03d}_skin")
        assert model.geom_bodyid[geom] == model.site_bodyid[site]
        # The skin sphere's cap lies inside the touch sensor's box.
        cap = model.geom_pos[geom] + [model.geom_size[geom, 0], 0, 0]
        assert np.all(np.abs(cap - model.site_pos[site]) <= model.site_size[site])


def test_cameras_at_the_paper_resolutions_with_optical_frames(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for cam in CAMERAS.values():
        c = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam.name)
        assert tuple(model.cam_resolution[c]) == (cam.width, cam.height)
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, camera_site(cam.name))
        cam_axes, optical = data.cam_xmat[c].reshape(3, 3), data.site_xmat[s].reshape(3, 3)
        np.testing.assert_allclose(optical[:, 0], cam_axes[:, 0], atol=1e-9)    # x right
        np.testing.assert_allclose(optical[:, 1], -cam_axes[:, 1], atol=1e-9)   # y down
        np.testing.assert_allclose(optical[:, 2], -cam_axes[:, 2], atol=1e-9)   # z forward
        np.testing.assert_allclose(data.site_xpos[s], data.cam_xpos[c], atol=1e-12)


def test_masses_and_inertias_are_plausible_and_shared_with_pinocchio(model):
    assert 60.0 < model.body_mass.sum() < 120.0
    for side in SIDES:
        arm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_shoulder")
        assert 4.0 < model.body_subtreemass[arm] < 10.0
    moving = model.body_mass[1:] > 0
    assert np.all(model.body_inertia[1:][moving] > 0)
    pmodel = pin.buildModelFromMJCF(str(robot_model_path()))
    assert sum(i.mass for i in pmodel.inertias) == pytest.approx(model.body_mass.sum(), rel=1e-9)


def test_left_side_is_the_mirror_of_the_right(model):
    data = mujoco.MjData(model)
    rng = np.random.default_rng(2)
    for side_joints in zip(*(arm_joint_names(s) + [j for j in hand_joint_names(s)] for s in SIDES)):
        value = rng.uniform(*model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                               side_joints[0])])
        for joint in side_joints:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            data.qpos[model.jnt_qposadr[j]] = value
    mujoco.mj_kinematics(model, data)
    for i in range(0, 268, 17):
        left = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"left_taxel_{i:03d}")
        right = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"right_taxel_{i:03d}")
        np.testing.assert_allclose(data.site_xpos[left] * [1, -1, 1], data.site_xpos[right], atol=1e-12)
    for side in SIDES:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, hand_frame(side)) >= 0


def test_pinocchio_and_mujoco_agree_on_forward_kinematics(model):
    """Every body and site (taxels, fingertips, camera optical frames), random configurations."""
    data = mujoco.MjData(model)
    pmodel = pin.buildModelFromMJCF(str(robot_model_path()))
    pdata = pmodel.createData()
    joints = [name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    index = [pmodel.idx_qs[pmodel.getJointId(j)] for j in joints]
    sites = [pmodel.getFrameId(name(model, mujoco.mjtObj.mjOBJ_SITE, s)) for s in range(model.nsite)]
    bodies = [pmodel.getFrameId(name(model, mujoco.mjtObj.mjOBJ_BODY, b), pin.BODY)
              for b in range(1, model.nbody)]
    rng = np.random.default_rng(7)
    worst_pos = worst_rot = 0.0
    for _ in range(20):
        low = np.where(model.jnt_limited, model.jnt_range[:, 0], -2.0)
        high = np.where(model.jnt_limited, model.jnt_range[:, 1], 2.0)
        q = rng.uniform(low, high)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        qp = np.zeros(pmodel.nq)
        qp[index] = q
        pin.framesForwardKinematics(pmodel, pdata, qp)
        for s, frame in enumerate(sites):
            worst_pos = max(worst_pos, np.abs(pdata.oMf[frame].translation - data.site_xpos[s]).max())
            worst_rot = max(worst_rot, np.abs(pdata.oMf[frame].rotation
                                              - data.site_xmat[s].reshape(3, 3)).max())
        for b, frame in enumerate(bodies, start=1):
            worst_pos = max(worst_pos, np.abs(pdata.oMf[frame].translation - data.xpos[b]).max())
    assert worst_pos <= 1e-6 and worst_rot <= 1e-6
