<!-- Flat ground + CyberDog2 + the door (door.xml), for the door task (SymmLoco's
     cyber2_push_door). The robot's contacts with the floor are those of scene_flat.xml.

     Robot-door contacts are explicit pairs with the panel (the panel's contype and
     conaffinity are 0, so nothing else touches it). Which, and why:
       - FL_foot, FR_foot (spheres): the push itself, the only contacts the task wants;
       - FL_calf, FR_calf (knee spheres) and FL_calf_rod, FR_calf_rod (shank capsules,
         inactive against the floor): a front shank or knee on the panel, which the
         reference ends the episode for (calf contact); without them a shank would pass
         through the door and a push with the shins would go unseen;
       - FL_thigh, FR_thigh, trunk, head, head_top: the front of the body, which meets the
         panel when the robot leans into it while rising or walks into it on four legs
         (the head is the robot's most forward point); the reference ends the episode
         for these too, and without them the body could pass through a half-open door.
     Left out:
       - the rear legs: they reach the door's plane only after the body has passed it,
         with the panel swung away to the hinge side;
       - the door frames: with |dy| <= 0.2 their inner faces are >= 0.225 m from the
         robot's centre line and the robot is 0.155 m wide per side, so only a sideways
         drift of 7 cm or more reaches them (the reference collides them);
       - panel-floor (the panel hangs 2 cm above the floor), panel-frames (the hinge, not
         a contact, holds the panel), frames-floor (both static): these cannot happen.
     Pair friction: set per env by the task to the robot's DR friction mu (PhysX averages
     the robot's mu and the door's, and the reference gives the door the robot's mu); the
     value here is the nominal mu = 2. condim 3 as for the floor contacts. -->
<mujoco model="cyberdog2_door">
  <include file="cyberdog2.xml"/>
  <include file="door.xml"/>

  <statistic center="0.5 0 0.6" extent="2.5"/>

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
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <!-- as in scene_flat.xml: the task writes (mu_robot + 0.2) / 2 per env -->
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane"
          contype="1" conaffinity="0" priority="1" condim="3" friction="1.1 0.005 0.0001"/>
  </worldbody>

  <contact>
    <pair geom1="FL_foot" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="FR_foot" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="FL_calf" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="FR_calf" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="FL_calf_rod" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="FR_calf_rod" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="FL_thigh" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="FR_thigh" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="trunk" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="head" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
    <pair geom1="head_top" geom2="door_panel" condim="3" friction="2 2 0.005 0.0001 0.0001"/>
  </contact>

  <keyframe>
    <!-- base z 0.11, sit pose; right door at dx 0.5, dy 0, closed -->
    <key name="sit" qpos="0 0 0.11 1 0 0 0
                          0 -1.396160558 2.356020942  0 -1.396160558 2.356020942
                          0 -1.396160558 2.356020942  0 -1.396160558 2.356020942  0"
         mpos="0.5 0.45 1.42" mquat="0.70710678 0 0 -0.70710678"/>
  </keyframe>
</mujoco>
