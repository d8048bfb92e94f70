<!-- Flat ground + Go1. The floor has priority 1, so its friction and condim decide every
     robot-floor contact (see README.md). -->
<mujoco model="go1_flat">
  <include file="go1.xml"/>

  <statistic center="0 0 0.2" extent="1.0"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>

  <asset>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"/>
  </asset>

  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" directional="true"/>
    <!-- friction 1.675 = PhysX average of the robot's 1.0 and the mean tile friction
         U(0.7, 4.0); the dribble task writes each env's tile value (1 + mu_tile) / 2 -->
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane"
          contype="1" conaffinity="0" priority="1" condim="3" friction="1.675 0.005 0.0001"/>
  </worldbody>

  <keyframe>
    <!-- base z 0.34, the default pose (action 0) -->
    <key name="home" qpos="0 0 0.34 1 0 0 0  0.1 0.8 -1.5  -0.1 0.8 -1.5  0.1 1 -1.5  -0.1 1 -1.5"/>
  </keyframe>
</mujoco>
