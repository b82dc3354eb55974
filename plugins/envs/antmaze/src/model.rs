//! The D4RL ant MJCF (D4RL's `locomotion/assets/ant.xml`), written here from its published facts, plus the
//! maze's wall blocks generated from the grid (D4RL `maze_env.py`: 4 m blocks).

use crate::maze::Maze;
use std::fmt::Write;

/// The ant on its floor; `{WALLS}` is replaced by the maze blocks.
///
/// - compiler `inertiafromgeom`, angles in degrees, local coordinates (MuJoCo 3's only mode);
/// - timestep 0.02 s with RK4;
/// - joint defaults limited, armature 1, damping 1 (the free `root` joint: unlimited, no
///   armature or damping, as in the standard ant);
/// - geom defaults condim 3, conaffinity 0 (so the ant collides with the floor and walls,
///   which have conaffinity 1, but not with itself), margin 0.01, friction 1 0.5 0.5,
///   solref .02 1, solimp .8 .8 .01, density 5;
/// - torso: sphere r 0.25 at z 0.75; four legs of r 0.08 capsules: a hip segment from the
///   centre to (±0.2, ±0.2), a thigh of the same length along the same diagonal, and an ankle
///   segment of twice that; hips rotate about z (±30°), ankles about the horizontal axis
///   normal to the leg (30..70° on legs 1 and 4, −70..−30° on legs 2 and 3);
/// - 8 motors, gear 1, ctrlrange ±30, in actuator order hip_4, ankle_4, hip_1, ankle_1,
///   hip_2, ankle_2, hip_3, ankle_3.
const ANT_TEMPLATE: &str = r#"<mujoco model="augur_d4rl_antmaze">
  <compiler inertiafromgeom="true" angle="degree"/>
  <option timestep="0.02" integrator="RK4"/>
  <default>
    <joint limited="true" armature="1" damping="1"/>
    <geom condim="3" conaffinity="0" margin="0.01" friction="1 0.5 0.5" solref=".02 1" solimp=".8 .8 .01" density="5.0" rgba="0.8 0.6 0.4 1"/>
  </default>
  <worldbody>
    <light directional="true" pos="0 0 100" dir="0 0 -1" diffuse="1 1 1"/>
    <geom name="floor" type="plane" pos="0 0 0" size="40 40 40" conaffinity="1" condim="3" rgba="0.8 0.9 0.8 1"/>
    <body name="torso" pos="0 0 0.75">
      <geom name="torso_geom" type="sphere" pos="0 0 0" size="0.25"/>
      <joint name="root" type="free" pos="0 0 0" limited="false" armature="0" damping="0" margin="0.01"/>
      <body name="front_left_leg" pos="0 0 0">
        <geom name="aux_1_geom" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint name="hip_1" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="left_leg_geom" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
          <body pos="0.2 0.2 0">
            <joint name="ankle_1" type="hinge" pos="0 0 0" axis="-1 1 0" range="30 70"/>
            <geom name="left_ankle_geom" type="capsule" fromto="0 0 0 0.4 0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg" pos="0 0 0">
        <geom name="aux_2_geom" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint name="hip_2" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="right_leg_geom" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
          <body pos="-0.2 0.2 0">
            <joint name="ankle_2" type="hinge" pos="0 0 0" axis="1 1 0" range="-70 -30"/>
            <geom name="right_ankle_geom" type="capsule" fromto="0 0 0 -0.4 0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="back_leg" pos="0 0 0">
        <geom name="aux_3_geom" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint name="hip_3" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="back_leg_geom" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
          <body pos="-0.2 -0.2 0">
            <joint name="ankle_3" type="hinge" pos="0 0 0" axis="-1 1 0" range="-70 -30"/>
            <geom name="third_ankle_geom" type="capsule" fromto="0 0 0 -0.4 -0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="right_back_leg" pos="0 0 0">
        <geom name="aux_4_geom" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint name="hip_4" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="rightback_leg_geom" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
          <body pos="0.2 -0.2 0">
            <joint name="ankle_4" type="hinge" pos="0 0 0" axis="1 1 0" range="30 70"/>
            <geom name="fourth_ankle_geom" type="capsule" fromto="0 0 0 0.4 -0.4 0" size="0.08"/>
          </body>
        </body>
      </body>
    </body>
{WALLS}  </worldbody>
  <actuator>
    <motor name="hip_4" joint="hip_4" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="ankle_4" joint="ankle_4" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="hip_1" joint="hip_1" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="ankle_1" joint="ankle_1" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="hip_2" joint="hip_2" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="ankle_2" joint="ankle_2" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="hip_3" joint="hip_3" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
    <motor name="ankle_3" joint="ankle_3" ctrllimited="true" ctrlrange="-30 30" gear="1"/>
  </actuator>
</mujoco>
"#;

/// Actuator (= action) order.
pub const ACTUATOR_NAMES: [&str; 8] = ["hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"];
/// Hinge joint order in qpos[7..15] / qvel[6..14].
pub const JOINT_NAMES: [&str; 8] = ["hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3", "hip_4", "ankle_4"];

/// The full MJCF of the ant in `maze`: one box `block_i_j` per wall cell at
/// (cell centre, 1.0) with half-size (s/2, s/2, 1) — 2 m tall — and contype = conaffinity = 1.
pub fn mjcf(maze: &Maze) -> String {
    let mut walls = String::new();
    let half = maze.scale() / 2.0;
    for i in 0..maze.rows() {
        for j in 0..maze.cols() {
            if !maze.is_free(i, j) {
                let [x, y] = maze.cell_to_xy(i, j);
                let _ = writeln!(
                    walls,
                    r#"    <geom name="block_{i}_{j}" type="box" pos="{x} {y} 1" size="{half} {half} 1" contype="1" conaffinity="1" rgba="0.7 0.5 0.3 1"/>"#
                );
            }
        }
    }
    ANT_TEMPLATE.replace("{WALLS}", &walls)
}
