"""Bring your own robot: the built-in arms, a user's MJCF arm, the errors for a bad one, and
MJX against the twin on the UR5e-class arm."""

import os

import mujoco
import numpy as np
import pytest

from conftest import QUIET, RANDOM_ARM, stack_params
from grind_mjx.control import EpisodeParams
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

GANTRY_XML = """
<mujoco model="gantry">
  <compiler angle="radian"/>
  <option timestep="0.01"/>
  <default><joint armature="0.05" damping="2"/></default>
  <worldbody>
    <light pos="0 0 3"/>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="bridge" pos="0.3 0 0.8">
      <joint name="x" type="slide" axis="1 0 0" range="-0.5 0.5" armature="0"/>
      <geom type="box" size="0.05 0.5 0.03" mass="8"/>
      <body name="carriage">
        <joint name="y" type="slide" axis="0 1 0" range="-0.4 0.4" armature="0"/>
        <geom type="box" size="0.05 0.05 0.05" mass="3"/>
        <body name="ram">
          <joint name="z" type="slide" axis="0 0 1" range="-0.4 0.1" armature="0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="2"/>
          <body name="wrist_a" pos="0 0 -0.3">
            <joint name="a" axis="0 0 1" range="-3 3"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.05" size="0.025" mass="0.5"/>
            <body name="wrist_b" pos="0 0 -0.05">
              <joint name="b" axis="0 1 0" range="-2 2"/>
              <geom type="capsule" fromto="0 0 0 0 0 -0.05" size="0.025" mass="0.4"/>
              <body name="wrist_c" pos="0 0 -0.05">
                <joint name="c" axis="0 0 1" range="-3 3"/>
                <geom type="cylinder" size="0.03 0.02" pos="0 0 -0.02" mass="0.2"/>
                <body name="tool_plate" pos="0 0 -0.04" quat="0 1 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="x" ctrlrange="-500 500"/>
    <motor joint="y" ctrlrange="-500 500"/>
    <motor joint="z" ctrlrange="-500 500"/>
    <motor joint="a" ctrlrange="-50 50"/>
  </actuator>
  <keyframe><key name="home" qpos="0.2 0 -0.075 0 0 0"/></keyframe>
</mujoco>
"""
"""A user's arm unlike either built-in: a 3-axis gantry with a 3-joint wrist, motors on four
joints and none on two, a flange that is a body, a keyframe "home", colliding geoms and its
own options."""
GANTRY = {"robot.flange": "tool_plate",
          "robot.servo_kp_n_m_per_rad": (60000.0, 60000.0, 60000.0, 3000.0, 3000.0, 3000.0),
          "robot.servo_kv_n_m_s_per_rad": (1500.0, 1500.0, 1500.0, 60.0, 60.0, 60.0),
          "robot.servo_torque_limit_n_m": (500.0, 500.0, 500.0, 50.0, 50.0, 50.0)}


@pytest.fixture(scope="module")
def gantry_xml(tmp_path_factory):
    path = tmp_path_factory.mktemp("arm") / "gantry.xml"
    path.write_text(GANTRY_XML)
    return str(path)


def _gantry(path, part="planar", **overrides):
    return Cell.build(part, **{"robot.mjcf": path, **GANTRY, **overrides}, **QUIET)


def test_the_built_in_arms_have_their_own_joints_and_servos(arm_cells):
    panda, ur = arm_cells["panda"]["planar"], arm_cells["ur5e"]["planar"]
    assert len(panda.arm.joints) == 7 and len(ur.arm.joints) == 6
    assert ur.arm.joints[0] == "arm/shoulder_pan" and ur.consts.q_start.shape == (1, 6)
    # the servos' stiffness in series at the TCP, read from the compiled model
    assert 40e3 < panda.consts.arm_tcp_stiffness_n_per_m < 60e3
    assert 20e3 < ur.consts.arm_tcp_stiffness_n_per_m < 40e3
    # the start posture holds the TCP at the taught start, tool down, in both
    for cell in (panda, ur):
        d = mujoco.MjData(cell.model)
        d.qpos[cell.ids.arm_qpos] = cell.consts.q_start[0]
        mujoco.mj_kinematics(cell.model, d)
        tcp = d.site_xpos[cell.ids.tcp_site]
        assert tcp[2] == pytest.approx(cell.consts.start_z_m[0] - cell.consts.nominal_press_m,
                                       abs=1e-4)
        assert d.site_xmat[cell.ids.tcp_site].reshape(3, 3)[2, 2] == pytest.approx(-1, abs=1e-6)


def test_the_ur_arm_holds_the_force_as_the_panda_does(arm_cells):
    """Open loop on the planar part, the taught press of 10 N at 2,000 N/m: each arm settles
    to the force of the part's spring in series with its own servos, as the stiffness the
    cell reads from the compiled model predicts (the UR-class arm gives way more)."""
    forces = {}
    for arm, cells in arm_cells.items():
        cell = cells["planar"]
        trace = Twin(cell).rollout(EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6)),
                                   np.zeros(100))
        forces[arm] = float(np.mean(trace["normal_force_n"][50:]))
        arm_k = cell.consts.arm_tcp_stiffness_n_per_m
        assert forces[arm] == pytest.approx(10.0 * arm_k / (2000.0 + arm_k), rel=0.01), arm
    assert forces["ur5e"] < forces["panda"] - 0.1


def test_a_users_arm_builds_with_servos_for_its_motors(gantry_xml):
    cell = _gantry(gantry_xml)
    m = cell.model
    assert cell.arm.joints == tuple(f"arm/{j}" for j in "xyzabc")
    # the four motors are replaced and the two bare joints get servos: six position servos
    assert [m.actuator(a).name for a in cell.ids.arm_act] == [f"arm/servo_{j}" for j in "xyzabc"]
    assert m.nu == 7  # the six servos and the spindle
    np.testing.assert_allclose(m.actuator_gainprm[cell.ids.arm_act, 0], GANTRY["robot.servo_kp_n_m_per_rad"])
    np.testing.assert_allclose(m.actuator_ctrlrange[cell.ids.arm_act[2]], [-0.4, 0.1])
    # the cell's options, not the file's; only the head-plate pair can touch
    assert m.opt.timestep == cell.cfg.physics_timestep_s
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert m.body_gravcomp[m.body("arm/ram").id] == 1
    # seeded by the home keyframe, the start posture puts the bridge over the path's start
    assert cell.consts.q_start[0][0] == pytest.approx(0.46 - 0.3, abs=1e-4)
    assert cell.consts.arm_tcp_stiffness_n_per_m == pytest.approx(60000.0, rel=1e-6)


def test_an_arm_in_degrees_gets_servo_ranges_in_radians(tmp_path):
    text = GANTRY_XML.replace('<compiler angle="radian"/>', '<compiler angle="degree"/>')
    for name, limit in (("a", "3"), ("b", "2"), ("c", "3")):  # the same ranges, in degrees
        degrees = f"{np.degrees(float(limit)):.4f}"
        text = text.replace(f'range="-{limit} {limit}"/>', f'range="-{degrees} {degrees}"/>', 1)
    path = tmp_path / "degrees.xml"
    path.write_text(text)
    cell = _gantry(str(path))
    a = cell.model.actuator("arm/servo_a").id
    np.testing.assert_allclose(cell.model.actuator_ctrlrange[a], [-3.0, 3.0], atol=1e-5)
    np.testing.assert_allclose(cell.model.actuator_ctrlrange[cell.ids.arm_act[0]], [-0.5, 0.5])


def test_a_users_arm_presses_and_measures_in_n_per_m(gantry_xml):
    cell = _gantry(gantry_xml)
    twin = Twin(cell)
    k = 3000.0
    press = 5.0 / k
    trace = twin.rollout(EpisodeParams(press - cell.consts.nominal_press_m, k, 0.3, 10.0,
                                       np.zeros(6)), np.zeros(150))
    indentation = 0.15 - trace["tcp_pos_m"][50:, 2]
    ratio = np.mean(trace["normal_force_n"][50:]) / np.mean(indentation) / k
    assert abs(ratio - 1.0) <= 0.04, ratio
    assert np.std(trace["normal_force_n"][50:]) < 0.05  # steady: the servos do not ring


@pytest.mark.parametrize("overrides, field", [
    ({"robot.flange": "no_such_body"}, "robot.flange"),
    ({"robot.joints": ("x", "y", "zz")}, "robot.joints[2]"),
    ({"robot.actuators": ("x",)}, "robot.actuators"),
    ({"robot.home_qpos_rad": (0.0, 0.0)}, "robot.home_qpos_rad"),
    ({"robot.servo_kp_n_m_per_rad": (1.0, 2.0)}, "robot.servo_kp_n_m_per_rad"),
    ({"robot.base_pos_m": (3.0, 0.0, 0.0)}, "robot.base_pos_m"),
    ({"robot.builtin": "ur5e"}, "robot.builtin"),
])
def test_a_bad_arm_is_refused_naming_the_field(gantry_xml, overrides, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        _gantry(gantry_xml, **overrides)


def test_an_arm_that_cannot_point_the_tool_down_is_refused(tmp_path):
    """Without its two tilting wrist joints the gantry's flange points sideways: reachable
    in position, never in orientation."""
    text = GANTRY_XML.replace('<joint name="b" axis="0 1 0" range="-2 2"/>', "")
    text = text.replace('quat="0 1 0 0"', 'quat="0.7071 0.7071 0 0"')
    text = text.replace('qpos="0.2 0 -0.075 0 0 0"', 'qpos="0.2 0 -0.075 0 0"')
    path = tmp_path / "sideways.xml"
    path.write_text(text)
    with pytest.raises(ValueError, match="cannot hold the tool.s orientation"):
        _gantry(str(path), **{"robot.servo_kp_n_m_per_rad": (5000.0,),
                              "robot.servo_kv_n_m_s_per_rad": (100.0,),
                              "robot.servo_torque_limit_n_m": (100.0,)})


def test_files_that_are_not_an_arm_are_refused(tmp_path, gantry_xml):
    broken = tmp_path / "broken.xml"
    broken.write_text(GANTRY_XML.replace("</worldbody>", ""))
    with pytest.raises(ValueError, match="robot.mjcf.*not an MJCF model that compiles"):
        _gantry(str(broken))
    with pytest.raises(ValueError, match="robot.mjcf must name an MJCF file"):
        _gantry(str(tmp_path / "missing.xml"))
    with pytest.raises(ValueError, match="robot.flange must name"):
        Cell.build("planar", **{"robot.mjcf": gantry_xml})
    with pytest.raises(ValueError, match="robot.builtin must be one of"):
        Cell.build("planar", **{"robot.builtin": "kuka"})
    with pytest.raises(ValueError, match="robot.flange is for a user's arm"):
        Cell.build("planar", **{"robot.flange": "flange"})


def test_the_run_directory_keeps_a_copy_of_the_users_arm(tmp_path, gantry_xml):
    from grind_mjx.task.overrides import with_overrides, with_paths_relative_to
    from grind_mjx.training.run_config import RunConfig
    from grind_mjx.training.run_dir import stage_user_files

    cfg = with_overrides(RunConfig(), {"env.robot.mjcf": gantry_xml, "env.robot.flange": "tool_plate"})
    saved = stage_user_files(cfg, str(tmp_path))
    assert saved.env.robot.mjcf == os.path.join("robot", "gantry.xml")
    with open(tmp_path / "robot" / "gantry.xml") as f:
        assert f.read() == GANTRY_XML
    resolved = with_paths_relative_to(saved.env, str(tmp_path))
    assert resolved.robot.mjcf == str(tmp_path / "robot" / "gantry.xml")
    assert stage_user_files(RunConfig(), str(tmp_path)) == RunConfig()  # a built-in: nothing


def test_arm_randomisation_draws_within_its_ranges_and_only_when_asked():
    plain = Twin(Cell.build("planar"), seed=3)
    drawn = [plain.sample_params() for _ in range(5)]
    assert all(p.arm_gain_scale is None and p.arm_damping_scale is None for p in drawn)
    again = Twin(Cell.build("planar"), seed=3)
    # off, the generator's stream is what it always was: the same episodes, draw for draw
    assert [float(p.offset_m) for p in drawn] == [float(again.sample_params().offset_m)
                                                  for _ in range(5)]
    twin = Twin(Cell.build("planar", **RANDOM_ARM), seed=3)
    params = [twin.sample_params() for _ in range(200)]
    gain = np.array([p.arm_gain_scale for p in params])
    damping = np.array([p.arm_damping_scale for p in params])
    assert 0.5 <= gain.min() < 0.6 and 1.8 < gain.max() <= 2.0
    assert 0.5 <= damping.min() < 0.7 and 3.3 < damping.max() <= 4.0
    assert abs(np.median(np.log(gain))) < 0.15  # log-uniform about 1
    assert [float(p.offset_m) for p in params[:5]] != [float(p.offset_m) for p in drawn]


def test_the_servo_gain_sets_the_arms_compliance_in_series():
    """The arm's stiffness in series with the part, measured from the open-loop force of a
    press at 5,000 N/m, scales with the servo gain drawn (within 5 %: friction couples in),
    and the stiffness the cell computes from the servos is within 15 % of it."""
    cell = Cell.build("planar", **RANDOM_ARM, **QUIET)
    twin, k = Twin(cell), 5000.0
    press = 5.0 / k
    measured = {}
    for scale in (0.5, 1.0, 2.0):
        params = EpisodeParams(press - cell.consts.nominal_press_m, k, 0.3, 10.0, np.zeros(6),
                               arm_gain_scale=scale, arm_damping_scale=2.0)
        f = float(np.mean(twin.rollout(params, np.zeros(100))["normal_force_n"][50:]))
        measured[scale] = f / (press - f / k)  # the arm's share of the press gives way
    for scale in (0.5, 2.0):
        assert measured[scale] / scale == pytest.approx(measured[1.0], rel=0.05), measured
    assert cell.consts.arm_tcp_stiffness_n_per_m == pytest.approx(measured[1.0], rel=0.15)
    assert twin.model.actuator_gainprm[cell.ids.arm_act[0], 0] == pytest.approx(
        2.0 * cell.consts.arm_kp[0])


def test_the_batched_twin_draws_each_episodes_arm_as_the_twin_does():
    """Two randomised arms in one `mujoco.batch`: each episode's force trace is the single
    twin's (within 1e-9 N, its float path), and the two arms press differently."""
    from grind_mjx.twin.batch_twin import BatchTwin

    cell = Cell.build("planar", **RANDOM_ARM, **QUIET)
    episodes = [EpisodeParams(0.002, 3000.0, 0.3, 10.0, np.zeros(6), arm_gain_scale=g,
                              arm_damping_scale=d) for g, d in ((0.5, 1.0), (2.0, 3.0))]
    got = BatchTwin(cell, nsim=2).run(lambda o, m: (np.zeros((len(o), 1)), m),
                                      episodes)["normal_force_n"]
    for i, params in enumerate(episodes):
        ref = Twin(cell).rollout(params, np.zeros(cell.cfg.episode_steps))["normal_force_n"]
        np.testing.assert_allclose(got[i], ref, atol=1e-9)
    assert abs(np.mean(got[0][50:]) - np.mean(got[1][50:])) > 0.05


def test_mjx_matches_plain_mujoco_on_the_ur_arm(ur_removal_rollout):
    """The MJX environment and the twin on the UR5e-class arm: the same force traces under
    the same dz, within the tolerance of the Panda-like arm's test (2 % of the target), with
    the arm as built and with a randomised one (softer servos, more damping). The cell has
    removal on (it shares the removal test's program): the groove's feedback is in both."""
    import jax
    import jax.numpy as jnp

    cell, rollout = ur_removal_rollout
    rng = np.random.default_rng(0)
    t = np.arange(200)
    # one episode per part (planar, curved, procedural, heightmap): the removal test's batch
    episodes = [EpisodeParams(0.004, 1300.0, 0.25, 10.0, np.zeros(6), part=0),
                EpisodeParams(-0.003, 3500.0, 0.45, 10.0, np.zeros(6), part=1,
                              arm_gain_scale=0.6, arm_damping_scale=3.0),
                EpisodeParams(0.002, 2000.0, 0.3, 10.0, np.zeros(6), part=2),
                EpisodeParams(0.0, 800.0, 0.35, 10.0, np.zeros(6), part=3,
                              arm_gain_scale=1.5, arm_damping_scale=0.7)]
    actions = np.stack([np.clip(0.3 * np.sin(2 * np.pi * t / 50 + i) + 0.05 * rng.normal(size=200),
                                -1, 1) for i in range(len(episodes))])
    trace = rollout(stack_params(episodes), jnp.asarray(actions, jnp.float32),
                    jax.random.split(jax.random.PRNGKey(0), len(episodes)))
    twin = Twin(cell)
    for i, params in enumerate(episodes):
        ref = twin.rollout(params, actions[i])
        assert len(ref["normal_force_n"]) == 200 and not np.any(np.asarray(trace["done"][i]))
        rms = np.sqrt(np.mean((np.asarray(trace["normal_force_n"][i]) - ref["normal_force_n"]) ** 2))
        assert rms <= 0.02 * cell.cfg.target_force_n, (i, rms)
        assert np.mean(ref["normal_force_n"] > 1.0) > 0.9
