<!-- Flat ground + CyberDog2, for stand_turn. The floor has priority 1, so its friction
     and condim decide every robot-floor contact (see README.md, "Friction"). -->
<mujoco model="cyberdog2_flat">
  <include file="cyberdog2.xml"/>

  <statistic center="0 0 0.15" extent="0.8"/>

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
    <!-- friction 1.1 = PhysX average of robot U(1, 3) mean 2 and floor 0.2; the task
         overwrites geom_friction[floor] per env with (mu_robot + mu_floor) / 2. -->
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane"
          contype="1" conaffinity="0" priority="1" condim="3" friction="1.1 0.005 0.0001"/>
  </worldbody>

  <keyframe>
    <!-- base z 0.11, sit pose (thigh -80 deg, calf 135 deg) -->
    <key name="sit" qpos="0 0 0.11 1 0 0 0
                          0 -1.396160558 2.356020942  0 -1.396160558 2.356020942
                          0 -1.396160558 2.356020942  0 -1.396160558 2.356020942"/>
  </keyframe>
</mujoco>
