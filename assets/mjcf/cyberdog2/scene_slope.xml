<!-- CyberDog2 on the slope task's terrain (symmrl.envs.slope_terrain): the flat floor
     and an inclined plane. The terrain is the union of the two half-spaces, i.e. the
     surface max(0, s (x - 2)): 2 m flat, then an incline of rise/run s. Each env writes
     its own incline (geom_pos, geom_quat of "incline") and both planes' friction; here
     it is the level-5 incline (s = 0.2). Both planes have priority 1, so their friction
     and condim decide every robot-terrain contact (see README.md, "Friction"). -->
<mujoco model="cyberdog2_slope">
  <include file="cyberdog2.xml"/>

  <statistic center="2 0 0.15" extent="3"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>

  <asset>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"/>
    <material name="incline" rgba="0.45 0.35 0.25 1"/>
  </asset>

  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" directional="true"/>
    <!-- friction 1.2 = PhysX average of robot U(1, 3) mean 2 and the terrain's 0.4 -->
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane"
          contype="1" conaffinity="0" priority="1" condim="3" friction="1.2 0.005 0.0001"/>
    <!-- rise/run 0.2: rotated by atan(0.2) about -y, through (2, 0, 0) -->
    <geom name="incline" type="plane" size="0 0 0.05" material="incline" pos="2 0 0"
          quat="0.99513332666807 0 -0.09853761796664 0"
          contype="1" conaffinity="0" priority="1" condim="3" friction="1.2 0.005 0.0001"/>
  </worldbody>

  <keyframe>
    <!-- spawn: x 1.5 on the flat part, base z 0.18, sit pose -->
    <key name="sit" qpos="1.5 0 0.18 1 0 0 0
                          0 -1.396160558 2.356020942  0 -1.396160558 2.356020942
                          0 -1.396160558 2.356020942  0 -1.396160558 2.356020942"/>
  </keyframe>
</mujoco>
