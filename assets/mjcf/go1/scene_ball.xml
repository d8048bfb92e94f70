<!-- Flat ground + Go1 + a soccer ball (size 3: r 0.0889 m, 0.318 kg nominal), for dribble.
     The ball touches the floor and every robot collision geom (contype 3). -->
<mujoco model="go1_ball">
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
    <body name="ball" pos="0.5 0 0.0889">
      <freejoint name="ball"/>
      <!-- solid sphere: I = 2/5 m r^2 (Isaac Gym recomputes it from the shape) -->
      <inertial pos="0 0 0" mass="0.318" diaginertia="0.00100530 0.00100530 0.00100530"/>
      <geom name="ball" type="sphere" size="0.0889" contype="3" conaffinity="1" condim="3"
            friction="1 0.005 0.0001" rgba="0.9 0.9 0.9 1"/>
    </body>
  </worldbody>

  <!-- the ball-floor contact is an explicit pair, so that it has its own friction and
       solref (the restitution of the tile under the ball; the dribble task writes both
       per env); the exclude keeps C MuJoCo from adding the dynamic contact too -->
  <contact>
    <pair name="ball_floor" geom1="floor" geom2="ball" condim="3"
          friction="1.675 1.675 0.005 0.0001 0.0001"/>
    <exclude body1="world" body2="ball"/>
  </contact>

  <keyframe>
    <key name="home" qpos="0 0 0.34 1 0 0 0  0.1 0.8 -1.5  -0.1 0.8 -1.5  0.1 1 -1.5  -0.1 1 -1.5  0.5 0 0.0889 1 0 0 0"/>
  </keyframe>
</mujoco>
