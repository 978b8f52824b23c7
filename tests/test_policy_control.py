"""The policy node's ROS-free core: newest complete observations, chunk timing and replanning,
temporal ensembling, refusing bad chunks, holding, and per-tick step limits."""
import numpy as np
import pytest

from star_msgs_py import rotations
from star_msgs_py.contract import CAMERAS
from star_msgs_py.vectors import HAND_SLICES, RobotVector, pack
from star_policy.control.chunking import ActionChunker
from star_policy.control.controller import PolicyController
from star_policy.control.observations import ObservationCache, Snapshot, stream_keys
from star_policy.control.safety import SafetyLimits, StepLimiter, chunk_problem, hand_joint_bounds

MS = 1_000_000
PERIOD = 1e9 / 30
LIMITS = SafetyLimits()


def pose(x=0.5, y=0.3, z=0.9, quat=(0.0, 0.0, 0.0, 1.0)):
    return np.array([x, y, z, *quat])


def state_vector(x=0.5, hand=0.0):
    return pack(RobotVector(pose(x), pose(x, -0.3), np.full(10, hand), np.full(10, hand)))


def target_chunk(dx_per_step=0.0, horizon=50, joints=0.0):
    """A chunk of targets from :func:`state_vector`: the left EE moves dx per step along x, the
    hands go to ``joints``."""
    chunk = np.repeat(state_vector()[None], horizon, 0)
    chunk[:, 0] += dx_per_step * np.arange(horizon)
    for hand in HAND_SLICES.values():
        chunk[:, hand] = joints
    return chunk


def cache(max_age_s=0.2):
    keys = stream_keys(tuple(CAMERAS), True)
    return ObservationCache(tuple(CAMERAS), True, 224, {k: max_age_s for k in keys
                                                         if k != "instruction"})


def fill(c: ObservationCache, stamp_ns: int, x=0.5, skip=()):
    rng = np.random.default_rng(0)
    for name, cam in CAMERAS.items():
        if f"{name}/image" not in skip:
            c.put(f"{name}/image", stamp_ns, rng.integers(0, 255, (cam.height // 8, cam.width // 8, 3),
                                                          dtype=np.uint8))
    for side in ("left", "right"):
        c.put(f"{side}_hand/tactile", stamp_ns, np.zeros(268, np.float32))
        c.put(f"{side}_arm/ee_pose", stamp_ns, pose(x, 0.3 if side == "left" else -0.3))
    c.put("joint_states", stamp_ns, {"left": np.zeros(10), "right": np.zeros(10)})
    c.put("instruction", stamp_ns, "pick up the can")


# -- observations ------------------------------------------------------------------------------
def test_snapshot_is_complete_letterboxed_and_packs_the_state():
    c = cache()
    assert "instruction: nothing received" in c.snapshot(0)
    fill(c, 100 * MS)
    snap = c.snapshot(150 * MS)
    assert isinstance(snap, Snapshot) and snap.time_ns == 150 * MS
    assert snap.observation.images["head_camera"].shape == (224, 224, 3)
    assert snap.observation.images["head_camera"][:20].max() == 0          # letterbox padding
    assert snap.observation.tactile_images.shape == (2, 224, 224, 3)
    np.testing.assert_allclose(snap.state, state_vector())
    assert snap.stamps_ns["left_arm/ee_pose"] == 100 * MS


def test_stale_and_missing_streams_are_named():
    c = cache(max_age_s=0.1)
    fill(c, 0, skip=("head_camera/image",))
    problems = c.snapshot(150 * MS)
    assert any(p.startswith("head_camera/image: nothing") for p in problems)
    assert any(p.startswith("left_arm/ee_pose: 150 ms old") for p in problems)
    assert not any(p.startswith("instruction") for p in problems)         # latched: never ages


def test_clear_drops_samples_from_before_a_reset():
    c = cache()
    fill(c, 100 * MS)
    generation = c.generation
    c.clear(200 * MS)
    assert c.generation == generation + 1
    fill(c, 150 * MS)                                  # in flight from before the reset
    assert "joint_states: nothing received" in c.snapshot(210 * MS)
    fill(c, 205 * MS)
    assert isinstance(c.snapshot(210 * MS), Snapshot)


# -- chunking ----------------------------------------------------------------------------------
def test_command_follows_the_chunk_in_time_and_ends_with_it():
    chunker = ActionChunker(30.0, 50, replan_steps=10)
    chunk = np.arange(50, dtype=np.float32)[:, None].repeat(64, 1)
    t0 = 1_000 * MS
    assert chunker.command(t0) is None and chunker.wants_chunk(t0)
    chunker.add(chunk, t0)
    assert chunker.command(t0)[0] == 0
    assert chunker.command(t0 + int(7.5 * PERIOD))[0] == 7        # the step that is due
    assert not chunker.wants_chunk(t0 + int(9.5 * PERIOD))
    assert chunker.wants_chunk(t0 + int(10 * PERIOD))
    assert chunker.wants_chunk(t0 + int(6 * PERIOD), latency_ns=4 * PERIOD)  # ask early
    assert chunker.command(t0 + int(49.5 * PERIOD))[0] == 49
    assert chunker.command(t0 + int(50 * PERIOD)) is None          # nothing beyond the horizon
    newer = chunk + 100
    chunker.add(newer, t0 + int(10 * PERIOD))
    assert chunker.command(t0 + int(12 * PERIOD))[0] == 102       # newest chunk, its own step
    with pytest.raises(ValueError):
        ActionChunker(30.0, 50, replan_steps=0)


def test_temporal_ensemble_weights_older_chunks_more_and_keeps_unit_quaternions():
    chunker = ActionChunker(30.0, 50, replan_steps=1, ensemble_decay=0.5)
    a = np.zeros((50, 64), np.float32)
    a[:, 6] = a[:, 13] = 1.0
    b = a.copy()
    b[:, 0] = 1.0
    b[:, 3:7] = [0.0, 0.0, np.sin(0.25), np.cos(0.25)]      # 0.5 rad about z
    chunker.add(a, 0)
    chunker.add(b, int(PERIOD))
    out = chunker.command(int(2 * PERIOD))
    w = np.exp(-0.5 * np.arange(2))
    w /= w.sum()
    assert out[0] == pytest.approx(w[1])
    assert np.linalg.norm(out[3:7]) == pytest.approx(1.0, abs=1e-6)
    angle = float(rotations.angle_between(out[3:7], [0, 0, 0, 1.0]))
    assert 0.0 < angle < 0.25                               # closer to the older chunk's


# -- safety ------------------------------------------------------------------------------------
def test_bad_chunks_are_named():
    state = state_vector(hand=0.2)
    good = target_chunk(0.001, joints=0.2)
    assert chunk_problem(good, state, LIMITS) is None
    bad = good.copy()
    bad[3, 2] = np.nan
    assert "NaN" in chunk_problem(bad, state, LIMITS)
    far = target_chunk(0.025)                     # 1.23 m by the last step
    assert "left EE offset" in chunk_problem(far, state, LIMITS)
    zero_quat = good.copy()
    zero_quat[:, 10:14] = 0.0
    assert "right EE quaternion" in chunk_problem(zero_quat, state, LIMITS)
    padded = good.copy()
    padded[0, 40] = 1.0
    assert "padding" in chunk_problem(padded, state, LIMITS)
    # hand targets are absolute: the bound is on how far they are from the current joints
    assert chunk_problem(target_chunk(joints=3.0), state_vector(hand=0.0), LIMITS) is None
    assert "hand joint offset 3.30" in chunk_problem(target_chunk(joints=-1.5),
                                                     state_vector(hand=1.8), LIMITS)


def test_the_chunk_bound_admits_what_the_step_limit_can_execute():
    # A demonstrated hand-over reach (0.52 m within one chunk) was refused at a 0.5 m bound:
    # every chunk the per-tick limit could play out in full is an action of this robot.
    assert LIMITS.max_chunk_offset_m >= LIMITS.max_ee_step_m * 49
    assert chunk_problem(target_chunk(LIMITS.max_ee_step_m), state_vector(),
                         LIMITS) is None                                         # 0.98 m


def test_step_limiter_bounds_every_tick():
    limits = SafetyLimits(max_ee_step_m=0.01, max_ee_step_rad=0.05, max_joint_step_rad=0.1)
    limiter = StepLimiter(limits)
    start = state_vector()
    limiter.reset(start)
    target = start.copy()
    target[0] = 0.6
    target[HAND_SLICES["left"]] = 1.0
    target[3:7] = [0.0, 0.0, np.sin(0.5), np.cos(0.5)]      # 1 rad away
    first, limited = limiter.limit(target)
    assert limited
    assert np.linalg.norm(first[:3] - start[:3]) == pytest.approx(0.01, rel=1e-5)
    assert float(rotations.angle_between(first[3:7], start[3:7])) == pytest.approx(0.05, rel=1e-4)
    np.testing.assert_allclose(first[HAND_SLICES["left"]], 0.1, rtol=1e-6)
    np.testing.assert_allclose(first[7:14], start[7:14], atol=1e-7)     # the right arm stays
    for _ in range(200):
        out, limited = limiter.limit(target)
    np.testing.assert_allclose(out, target, atol=1e-6)
    assert not limited


# -- the controller ----------------------------------------------------------------------------
def controller(max_age_s=0.2, **limits):
    return PolicyController(cache(max_age_s), ActionChunker(30.0, 50, replan_steps=10),
                            SafetyLimits(**limits))


def test_first_command_starts_from_the_measured_state_then_follows_the_chunk():
    ctl = controller(max_ee_step_m=0.005)
    fill(ctl.cache, 0)
    assert ctl.tick(10 * MS).command is None and ctl.tick(10 * MS).hold   # no chunk yet
    snap = ctl.request(10 * MS)
    assert isinstance(snap, Snapshot)
    assert ctl.deliver(target_chunk() + _offset(0.02), snap, 30 * MS) is None   # a 2 cm jump
    tick = ctl.tick(40 * MS)
    assert tick.hold is None and tick.limited
    assert tick.command[0] == pytest.approx(0.505, abs=1e-6)    # 0.5 + one limited step
    assert ctl.request(50 * MS) is None                         # chunk fresh: no inference


def _offset(dx):
    out = np.zeros((50, 64), np.float32)
    out[:, 0] = dx
    return out


def test_stale_observation_holds_the_last_command():
    ctl = controller(max_age_s=0.1)
    fill(ctl.cache, 0)
    ctl.deliver(target_chunk(0.001), ctl.request(0), 20 * MS)
    sent = ctl.tick(33 * MS).command
    held = ctl.tick(150 * MS)                                   # every stream is 150 ms old
    assert held.hold.startswith("stale or missing observation")
    np.testing.assert_array_equal(held.command, sent)
    assert ctl.counts["held_ticks"] == 1
    assert isinstance(ctl.request(400 * MS), list)              # replan due, data stale: none


def test_nan_chunk_is_refused_and_the_last_command_holds():
    ctl = controller()
    fill(ctl.cache, 0)
    ctl.deliver(target_chunk(0.001), ctl.request(0), 10 * MS)
    sent = ctl.tick(20 * MS).command
    fill(ctl.cache, 330 * MS)
    snap = ctl.request(340 * MS)                                # replan point reached
    bad = target_chunk(0.001)
    bad[:, 20] = np.nan
    assert "NaN" in ctl.deliver(bad, snap, 350 * MS)
    assert ctl.counts["refused_chunks"] == 1
    assert ctl.request(351 * MS) is None                        # backs off one period
    tick = ctl.tick(360 * MS)                                   # the old chunk still covers
    assert tick.hold is None and tick.command[0] == pytest.approx(sent[0] + 0.010, abs=1e-4)
    fill(ctl.cache, int(2e9))
    assert ctl.tick(int(2e9)).hold == "no action chunk covers this tick yet"   # chunk over


def test_reset_discards_a_chunk_computed_before_it():
    ctl = controller()
    fill(ctl.cache, 0)
    snap = ctl.request(0)
    ctl.reset(5 * MS)
    assert "reset" in ctl.deliver(target_chunk(), snap, 10 * MS)
    assert ctl.tick(20 * MS).command is None
    ctl.reset(30 * MS, enabled=False)
    fill(ctl.cache, 40 * MS)
    assert ctl.request(50 * MS) is None and ctl.tick(50 * MS).hold == "disabled"


def test_hand_joints_stay_inside_the_hands_ranges():
    ranges = {j: [0.0, 1.0] for j in ("thumb_cmc_roll", "thumb_cmc_yaw", "thumb_mcp",
                                      "index_abduction", "ring_abduction", "little_abduction",
                                      "index_mcp", "middle_mcp", "ring_mcp", "little_mcp")}
    ranges["index_abduction"] = [-0.25, 0.35]
    limiter = StepLimiter(SafetyLimits(max_joint_step_rad=10.0), hand_joint_bounds(ranges))
    target = state_vector(hand=-0.5)
    out, _ = limiter.limit(target)
    assert out[HAND_SLICES["left"]][3] == pytest.approx(-0.25)
    assert out[HAND_SLICES["right"]][0] == 0.0 and out[0] == target[0]     # EE unbounded
    with pytest.raises(ValueError, match="little_mcp"):
        hand_joint_bounds({k: v for k, v in ranges.items() if k != "little_mcp"})
