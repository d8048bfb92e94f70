<!-- The door of SymmLoco's push_door task, written from the numbers of its door.urdf
     (legged_gym/resources/robots/cyberdog2/urdf/door.urdf). Included by scene_door.xml
     after the robot, so the robot's free joint stays at qpos[0:7] and the hinge is the
     last joint (qpos[19], qvel[18]).

     door_root (mocap: fixed in space, its pose is the state's data.mocap_pos/mocap_quat,
     written at every reset) is the URDF's root link left_door_frame: the hinge-side frame
     box 0.05 x 0.06 x 2.84, with the latch-side frame (right_door_frame, a fixed joint at
     +0.97 x) welded to it. door_panel hangs on the hinge at (0.025, 0.03, 0): box
     0.9 x 0.05 x 2.8 centred at (0.45, -0.025, 0), hinge axis z, range [0, pi/2].

     Right door (the reference's default): door_root at robot + (dx, 0.45 + dy, 1.42),
     quat (w x y z) (0.7071, 0, 0, -0.7071), hinge on the robot's +y side. Left door: at
     (dx, -0.45 + dy, 1.42), quat (0, 0.7071, 0.7071, 0), the exact mirror image. Both open
     by swinging away from the robot (+x). symmrl.envs.door_scene holds these numbers.

     Mass: the URDF has no inertial; Isaac Gym gives the panel density x volume. Here the
     inertial is the panel's at density 225 kg/m^3 (the middle of the DR range U(200, 250)):
     0.126 m^3 -> 28.35 kg, I = m/12 (b^2 + c^2) about the panel's own axes. The task
     scales mass and inertia by density / 225 per env. The frames are static (no mass).

     Contacts: the panel collides only through the explicit pairs in scene_door.xml (its
     contype = conaffinity = 0), so it never touches the floor (its bottom is 2 cm above
     it) or the frames it hangs on. The frames have no contacts at all (see
     scene_door.xml). Pair friction is written per env (the robot's DR friction). -->
<mujoco model="door">
  <default>
    <default class="door">
      <geom contype="0" conaffinity="0" condim="3" group="1" rgba="0.55 0.35 0.2 1"/>
      <joint damping="0.03" frictionloss="0.0125" armature="0" limited="true"/>
    </default>
  </default>

  <worldbody>
    <body name="door_root" mocap="true" pos="0.5 0.45 1.42" quat="0.70710678 0 0 -0.70710678"
          childclass="door">
      <geom name="door_frame_hinge" type="box" size="0.025 0.03 1.42" rgba="0.4 0.4 0.45 1"/>
      <geom name="door_frame_latch" type="box" size="0.025 0.03 1.42" pos="0.97 0 0"
            rgba="0.4 0.4 0.45 1"/>
      <body name="door_panel" pos="0.025 0.03 0">
        <inertial pos="0.45 -0.025 0" mass="28.35"
                  diaginertia="18.52790625 20.435625 1.91953125"/>
        <joint name="door_hinge" type="hinge" axis="0 0 1" range="0 1.5707963268"/>
        <geom name="door_panel" type="box" size="0.45 0.025 1.4" pos="0.45 -0.025 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
