"""The simulated STAR robot in a task scene: commands in, sensor readings out, no ROS.

Commands follow the contract: end-effector targets (base_link) through arm IK, the 10
actuated joints of each hand, and a base twist. Readings: every robot joint, end-effector
poses in base_link, tactile forces and taxel positions in the hand base frame, and the
episode's subtask status. Time is an integer count of nanoseconds advanced by whole steps.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import BASE_FRAME, SIDES, TAXELS_PER_HAND, hand_frame, hand_joint_names
from star_msgs_py.episode_codec import EpisodeStatus
from star_msgs_py.robot_description import robot_model_path
from star_msgs_py.taxels import default_layout

from .config import SimConfig
from .description.robot import BASE_JOINTS, arm_joint_names, load_robot_spec
from .disturbance import Disturbances
from .kinematics import ArmIK, IkResult, RobotKinematics
from .scene import scene_mjcf
from .tactile import TaxelSensor
from .tasks.episode import EpisodeTracker
from .tasks.initial_state import object_poses
from .tasks.predicates import SceneQuery
from .tasks.spec import TaskSpec, load_task

_SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_RANGE_SLACK_RAD = 1e-6   # a hand command this close outside its range clamps silently


@dataclass(frozen=True)
class HandCommandReport:
    """What a hand command did with its joints: names it did not know, values it clamped."""

    applied: list[str]
    unknown: list[str]
    clamped: list[str]


class Simulation:
    """One MuJoCo scene of the robot and a task, with its episode tracker."""

    def __init__(self, config: SimConfig):
        self.config = config
        self.robot_spec = load_robot_spec()
        self.kinematics = RobotKinematics(robot_model_path())
        self.sensor = TaxelSensor(default_layout().sensor, noise=config.tactile_noise)
        self.dt_ns = int(round(config.timestep * 1e9))
        self.time_ns = 0
        self.task: TaskSpec | None = None
        self.seed = config.seed
        self.load(config.task)
        self.reset(config.seed)

    # -- building ------------------------------------------------------------------------------
    def load(self, task: str) -> None:
        """Compile the task's scene (an unknown task raises and leaves the current one loaded)."""
        spec = load_task(task)
        model = mujoco.MjModel.from_xml_string(scene_mjcf(
            spec, self.dt_ns / 1e9, self.config.contact_solref, self.config.contact_solimp))
        self.task, self.model, self.data = spec, model, mujoco.MjData(model)
        joint, body, sensor, site = (
            lambda name, kind=kind: mujoco.mj_name2id(model, kind, name)
            for kind in (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY,
                         mujoco.mjtObj.mjOBJ_SENSOR, mujoco.mjtObj.mjOBJ_SITE))
        robot = [j for j in range(model.njnt) if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE]
        self.joint_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in robot]
        self._qadr = model.jnt_qposadr[robot]
        self._dadr = model.jnt_dofadr[robot]
        self._pin_q = self.kinematics.q_index(self.joint_names)
        actuator_of = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[a, 0]): a
                       for a in range(model.nu)}
        self._home_ctrl = np.zeros(model.nu)
        self._home_qpos = model.qpos0.copy()
        for name, angle in self.robot_spec["home"].items():
            for full in (name, *(f"{side}_{name}" for side in SIDES)):
                if full in actuator_of:
                    self._home_ctrl[actuator_of[full]] = angle
                    self._home_qpos[model.jnt_qposadr[joint(full)]] = angle
        self._hand_act = {side: np.array([actuator_of[n] for n in hand_joint_names(side)])
                          for side in SIDES}
        self._hand_index = {side: {n: k for k, n in enumerate(hand_joint_names(side))}
                            for side in SIDES}
        self._arm_act = np.concatenate([[actuator_of[n] for n in arm_joint_names(s)] for s in SIDES])
        self._base_act = np.array([actuator_of[n] for n in BASE_JOINTS])
        self._base_yaw_qadr = model.jnt_qposadr[joint("base_yaw")]
        self.ik = {}
        for side in SIDES:
            ids = [joint(n) for n in arm_joint_names(side)]
            home = self._home_qpos[model.jnt_qposadr[ids]]
            self.ik[side] = ArmIK(self.kinematics, side, model.jnt_range[ids, 0],
                                  model.jnt_range[ids, 1], home, self.config.ik)
        taxels = {side: [f"{side}_taxel_{i:03d}" for i in range(TAXELS_PER_HAND)] for side in SIDES}
        self._taxel_adr = {side: model.sensor_adr[[sensor(n) for n in taxels[side]]] for side in SIDES}
        self._taxel_site = {side: np.array([site(n) for n in taxels[side]]) for side in SIDES}
        self._hand_body = {side: body(hand_frame(side)) for side in SIDES}
        self._base_body = body(BASE_FRAME)
        self._object_qadr = {o["name"]: model.jnt_qposadr[joint(f"{o['name']}_free")]
                             for o in spec.objects}
        self._object_body = [body(o["name"]) for o in spec.objects]
        query = SceneQuery(model, [o["name"] for o in spec.objects], spec.table, spec.regions,
                           robot_root=model.body_rootid[self._base_body])
        self.tracker = EpisodeTracker(spec, query)

    def reset(self, seed: int) -> None:
        """Home posture, objects at their seeded poses, settled; the clock keeps running and
        moves on one physics step, so every episode starts at its own time (its identity on
        the contract) even when no step ran since the last reset."""
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        data.qpos[:] = self._home_qpos
        data.ctrl[:] = self._home_ctrl
        top = float(self.task.table["height"])
        for name, (position, quat) in object_poses(self.task, seed).items():
            adr = self._object_qadr[name]
            data.qpos[adr:adr + 3] = position + [0.0, 0.0, top]
            data.qpos[adr + 3:adr + 7] = quat
        self._arm_goal = data.ctrl[self._arm_act].copy()
        self._base_command = np.zeros(3)
        self._base_command_ns = -1
        model.opt.disableflags |= _SENSOR_OFF
        mujoco.mj_forward(model, data)
        for _ in range(int(round(self.config.settle_time * 1e9 / self.dt_ns))):
            mujoco.mj_step(model, data)
        self.seed = seed
        self.sensor.reseed(seed)
        self.time_ns += self.dt_ns
        self.tracker.start(data, seed, self.time_ns)
        self._episode_start_ns = self.time_ns
        self.disturbances = (Disturbances(self.config.disturbance, seed)
                             if self.config.disturbance.enabled else None)

    # -- commands ------------------------------------------------------------------------------
    def command_hand(self, side: str, names: list[str], positions: np.ndarray) -> HandCommandReport:
        """Position targets for some of a hand's 10 actuated joints; out-of-range ones clamp."""
        index = self._hand_index[side]
        applied, unknown, clamped = [], [], []
        t_s = self._disturbance_time(side)
        offset = None if t_s is None else self.disturbances.hand_offset(side, t_s)
        for name, value in zip(names, np.asarray(positions, dtype=float)):
            if name not in index:
                unknown.append(name)
                continue
            if offset is not None:
                value += offset[index[name]]
            act = self._hand_act[side][index[name]]
            low, high = self.model.actuator_ctrlrange[act]
            if not low - _RANGE_SLACK_RAD <= value <= high + _RANGE_SLACK_RAD:
                clamped.append(name)     # (a limit sent as float32 lies 1e-7 past it: no news)
            self.data.ctrl[act] = min(max(value, low), high)
            applied.append(name)
        return HandCommandReport(applied, unknown, clamped)

    def command_ee(self, side: str, pose: np.ndarray) -> IkResult:
        """Move one hand base toward ``pose`` (7,) in base_link: IK from the current state."""
        k = SIDES.index(side)
        t_s = self._disturbance_time(side)
        if t_s is not None:
            pose = self.disturbances.ee_target(side, t_s, pose)
        result = self.ik[side].solve(self.pin_configuration(), pose, seed=self._arm_goal[7 * k:7 * k + 7])
        self._arm_goal[7 * k:7 * k + 7] = result.q_arm
        return result

    def _disturbance_time(self, side: str) -> float | None:
        """Seconds into the episode if ``side``'s commands are to be disturbed now (disturbances
        on, its hand touching nothing), else None."""
        if self.disturbances is None or self.true_taxel_forces(side).sum() > 0:
            return None
        return (self.time_ns - self._episode_start_ns) / 1e9

    def command_base(self, twist: np.ndarray) -> bool:
        """Base velocity ``[vx, vy, vz, wx, wy, wz]`` in base_link (planar part used); True if
        it had to be limited to the base's maximum speeds."""
        wanted = np.array([twist[0], twist[1], twist[5]], dtype=float)
        low, high = self.model.actuator_ctrlrange[self._base_act].T
        self._base_command = np.clip(wanted, low, high)
        self._base_command_ns = self.time_ns
        return bool(np.any(self._base_command != wanted))

    def teleport(self, joints: dict[str, float] | None = None,
                 objects: dict[str, tuple] | None = None) -> None:
        """Put robot joints and objects (world position, MJCF quaternion w x y z) where given, at
        rest, and recompute the state, contacts included (scripted scenes and tests). Servos
        then hold the joints there; passive hand joints follow their couplings."""
        model, data = self.model, self.data
        actuator = {model.actuator_trnid[a, 0]: a for a in range(model.nu)}
        arm = list(self._arm_act)
        for name, value in (joints or {}).items():
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0 or model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                raise KeyError(f"no robot joint {name!r}")
            data.qpos[model.jnt_qposadr[j]] = value
            if j in actuator and model.actuator_dyntype[actuator[j]] == mujoco.mjtDyn.mjDYN_NONE:
                a = actuator[j]
                if a in arm:
                    self._arm_goal[arm.index(a)] = value
                if a not in self._base_act:
                    data.ctrl[a] = value
        for eq in range(model.neq):
            passive, driver = model.eq_obj1id[eq], model.eq_obj2id[eq]
            data.qpos[model.jnt_qposadr[passive]] = (model.eq_data[eq, 0] + model.eq_data[eq, 1]
                                                     * data.qpos[model.jnt_qposadr[driver]])
        for name, (position, quat) in (objects or {}).items():
            adr = self._object_qadr[name]
            data.qpos[adr:adr + 3] = position
            data.qpos[adr + 3:adr + 7] = quat
        data.qvel[:] = 0
        mujoco.mj_forward(model, data)

    # -- stepping ------------------------------------------------------------------------------
    def step(self, sense: bool = False) -> None:
        """One physics step; ``sense`` computes the touch sensors in it (only then: they cost)."""
        model, data = self.model, self.data
        timeout_ns = self.robot_spec["base"]["cmd_vel_timeout"] * 1e9
        vx, vy, wz = (self._base_command if self.time_ns - self._base_command_ns <= timeout_ns
                      and self._base_command_ns >= 0 else (0.0, 0.0, 0.0))
        yaw = data.qpos[self._base_yaw_qadr]
        c, s = np.cos(yaw), np.sin(yaw)
        data.ctrl[self._base_act] = (c * vx - s * vy, s * vx + c * vy, wz)
        slew = self.config.ik.max_joint_speed * self.dt_ns / 1e9
        current = data.ctrl[self._arm_act]
        data.ctrl[self._arm_act] = current + np.clip(self._arm_goal - current, -slew, slew)
        if sense:
            model.opt.disableflags &= ~_SENSOR_OFF
        else:
            model.opt.disableflags |= _SENSOR_OFF
        mujoco.mj_step(model, data)
        self.time_ns += self.dt_ns

    # -- readings ------------------------------------------------------------------------------
    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities of every robot joint, in ``joint_names`` order."""
        return self.data.qpos[self._qadr].copy(), self.data.qvel[self._dadr].copy()

    def pin_configuration(self) -> np.ndarray:
        """The robot's joint positions as a pinocchio configuration vector."""
        q = np.zeros(self.kinematics.model.nq)
        q[self._pin_q] = self.data.qpos[self._qadr]
        return q

    def ee_pose(self, side: str) -> np.ndarray:
        """Hand base pose in base_link, ``[x, y, z, qx, qy, qz, qw]``."""
        base, hand = self._base_body, self._hand_body[side]
        rot_base = self.data.xmat[base].reshape(3, 3)
        position = rot_base.T @ (self.data.xpos[hand] - self.data.xpos[base])
        rotation = rot_base.T @ self.data.xmat[hand].reshape(3, 3)
        return np.concatenate([position, rotations.from_matrix(rotation)])

    def object_poses(self) -> np.ndarray:
        """Ground truth of the task's objects, (N, 7) ``[x, y, z, qx, qy, qz, qw]`` in base_link,
        in the task file's order (sim only: for scripted experts and debugging)."""
        base = self._base_body
        rot_base = self.data.xmat[base].reshape(3, 3)
        out = np.empty((len(self._object_body), 7))
        for k, body in enumerate(self._object_body):
            out[k, :3] = rot_base.T @ (self.data.xpos[body] - self.data.xpos[base])
            out[k, 3:] = rotations.from_matrix(rot_base.T @ self.data.xmat[body].reshape(3, 3))
        return out

    def true_taxel_forces(self, side: str) -> np.ndarray:
        """Touch-sensor normal forces (N) of the last sensing step, canonical taxel order."""
        return self.data.sensordata[self._taxel_adr[side]].copy()

    def tactile(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """(sensor readings (268,) N, taxel positions (268, 3) in the hand base frame)."""
        hand = self._hand_body[side]
        offsets = self.data.site_xpos[self._taxel_site[side]] - self.data.xpos[hand]
        positions = offsets @ self.data.xmat[hand].reshape(3, 3)
        return self.sensor.read(self.true_taxel_forces(side)), positions.astype(np.float32)

    def detect(self) -> bool:
        """Run the subtask detectors on the current state; True when a subtask completed."""
        return self.tracker.update(self.data, self.time_ns)

    def episode_status(self) -> EpisodeStatus:
        return self.tracker.status(self.time_ns)
