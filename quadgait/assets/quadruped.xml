<!--
  quadgait: the cat-sized quadruped of Fukuoka, Habu & Fukui (2015), Fig. 7(b) of the seed.

  Per leg: a rotational shoulder/hip joint (pitch) and a linear elbow/knee joint along
  the leg. The paper gives no masses or lengths. These figures are the headline body: the
  one-body campaign's best confirmed candidate (experiments/headline_campaign.py,
  docs/headline.md), on which one speed schedule (speed_schedule.toml) and one k2 walk at
  low speed, trot in the middle and canter at the fast end, and with k2 = 0 trot at every
  speed; Table 1, unchanged, trots at about 1.07 m/s. It is the campaign's body variant
  (nine body parameters, docs/model.md) of the walk-trot body bundled before 0.6
  (speed_schedule_walktrot.toml), written out: every mass, inertia and position below
  is the one that variant compiled to, at full precision (tests/test_body.py checks it).

  Units SI, angles in radians (compiler angle="radian": without it hinge ranges are degrees).
  Legs are declared in the paper's order 1 LF, 2 LH, 3 RF, 4 RH, so joint, actuator and
  geom order follows it.

  Totals: trunk 0.862 kg + 4 x (0.197 + 0.321) kg = 2.93 kg; leg length in stance
  0.0902 + 0.13 = 0.22 m (hip to foot centre). Froude number v^2/(g*0.22) is 0.53 at
  1.07 m/s: cat-sized.
-->
<mujoco model="quadgait">
  <compiler angle="radian" autolimits="true"/>

  <!-- 1 ms Euler step (one CPG/PD update per physics step); Newton with few iterations:
       The design notes measured the same trot with iterations/ls_iterations 4/8, 2/4 and 1/4.
       eulerdamp off: joint damping is zero, nothing to integrate implicitly.
       tolerance 1e-5 (MuJoCo's default 1e-8 is out of float32's reach on a walk, so every
       step ran all iterations): 1.14x the fused rollout's speed at a sweep chunk (4 calls of
       2 x 32 sets, side by side); on the 480-set reference sweep (experiments/reference_check.py
       base current, replicates 16) 99.6 % the same gait names and 99.5 % of speeds within 2 %,
       where the model against itself at another batch shape gave 99.4 % and 99.8 %. -->
  <option timestep="0.001" integrator="Euler" solver="Newton" iterations="4" ls_iterations="8"
          tolerance="1e-5" cone="pyramidal">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <!-- No implicit collisions: the contacts that matter are the explicit pairs below. -->
    <geom contype="0" conaffinity="0" friction="1.1769 0.005 0.0001"/>
    <joint armature="0.001" damping="0"/>
    <!-- Plain motors: torque (hips) and force (linear joints) equal ctrl, no hidden gain, no limits. -->
    <motor gear="1" ctrllimited="false"/>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" rgba="0.8 0.85 0.9 1"/>

    <!-- Trunk: box 0.30 x 0.12 x 0.06 m, 0.862 kg. Its centre of mass 3.4 mm behind the box's
         centre (fore_mass_fraction 0.491: 49 % of its weight over the fore hips); roll and yaw
         inertia those of a uniform box, pitch inertia 1.098 x a uniform box's (pitch_inertia_ratio).
         The home key starts it at z = 0.2302 m, so that the feet (0.2202 m below the hips,
         radius 0.01 m) just touch the floor. -->
    <body name="trunk" pos="0 0 0.23">
      <freejoint name="root"/>
      <inertial pos="-0.00336415655951817 0 0" mass="0.8620098837962417" diaginertia="0.0012930148256943624 0.007385368869881279 0.007499485989027302"/>
      <geom name="trunk" type="box" size="0.15 0.06 0.03" rgba="0.55 0.45 0.35 1"/>

      <!-- Hips at x = +/-0.1913 m (fore/hind), y = +/-0.0958 m (left/right), z = 0.
           Hinge about -y: a positive angle moves the foot forward (docs/model.md, reading 4).
           Upper segment: 0.0902 m straight down, 0.197 kg (capsule r 0.012, no collision).
           Linear joint at its end: slide along the leg, positive = longer, range 0-0.2 m;
           its length l is the distance from the joint to the foot centre (Eq. 9).
           Moving part with its foot: 0.321 kg lumped at the foot (foot sphere r 0.01 m).
           The <inertial> elements state each body's mass and inertia; the geoms only collide and draw. -->
      <body name="LF_thigh" pos="0.19125604587632059 0.0958 0">
        <joint name="LF_hip" type="hinge" axis="0 -1 0" range="-1.6 1.6"/>
        <inertial pos="0 0 -0.04511709903228685" mass="0.19697239314989187" diaginertia="0.00019387374976747183 0.00019387374976747183 1.375387608620981e-05"/>
        <geom name="LF_thigh" type="capsule" fromto="0 0 0 0 0 -0.0902341980645737" size="0.012" rgba="0.3 0.3 0.35 1"/>
        <body name="LF_shank" pos="0 0 -0.0902341980645737">
          <joint name="LF_knee" type="slide" axis="0 0 -1" range="0 0.2"/>
          <inertial pos="0 0 0" mass="0.3209013053634924" diaginertia="2.8085231308697713e-05 2.8085231308697713e-05 2.8085231308697713e-05"/>
          <geom name="LF_mass" type="sphere" size="0.015" rgba="0.3 0.3 0.35 1"/>
          <geom name="LF_foot" type="sphere" size="0.01" rgba="0.9 0.3 0.2 1"/>
        </body>
      </body>
      <body name="LH_thigh" pos="-0.19125604587632059 0.0958 0">
        <joint name="LH_hip" type="hinge" axis="0 -1 0" range="-1.6 1.6"/>
        <inertial pos="0 0 -0.04511709903228685" mass="0.19697239314989187" diaginertia="0.00019387374976747183 0.00019387374976747183 1.375387608620981e-05"/>
        <geom name="LH_thigh" type="capsule" fromto="0 0 0 0 0 -0.0902341980645737" size="0.012" rgba="0.3 0.3 0.35 1"/>
        <body name="LH_shank" pos="0 0 -0.0902341980645737">
          <joint name="LH_knee" type="slide" axis="0 0 -1" range="0 0.2"/>
          <inertial pos="0 0 0" mass="0.3209013053634924" diaginertia="2.8085231308697713e-05 2.8085231308697713e-05 2.8085231308697713e-05"/>
          <geom name="LH_mass" type="sphere" size="0.015" rgba="0.3 0.3 0.35 1"/>
          <geom name="LH_foot" type="sphere" size="0.01" rgba="0.2 0.5 0.9 1"/>
        </body>
      </body>
      <body name="RF_thigh" pos="0.19125604587632059 -0.0958 0">
        <joint name="RF_hip" type="hinge" axis="0 -1 0" range="-1.6 1.6"/>
        <inertial pos="0 0 -0.04511709903228685" mass="0.19697239314989187" diaginertia="0.00019387374976747183 0.00019387374976747183 1.375387608620981e-05"/>
        <geom name="RF_thigh" type="capsule" fromto="0 0 0 0 0 -0.0902341980645737" size="0.012" rgba="0.3 0.3 0.35 1"/>
        <body name="RF_shank" pos="0 0 -0.0902341980645737">
          <joint name="RF_knee" type="slide" axis="0 0 -1" range="0 0.2"/>
          <inertial pos="0 0 0" mass="0.3209013053634924" diaginertia="2.8085231308697713e-05 2.8085231308697713e-05 2.8085231308697713e-05"/>
          <geom name="RF_mass" type="sphere" size="0.015" rgba="0.3 0.3 0.35 1"/>
          <geom name="RF_foot" type="sphere" size="0.01" rgba="0.9 0.6 0.2 1"/>
        </body>
      </body>
      <body name="RH_thigh" pos="-0.19125604587632059 -0.0958 0">
        <joint name="RH_hip" type="hinge" axis="0 -1 0" range="-1.6 1.6"/>
        <inertial pos="0 0 -0.04511709903228685" mass="0.19697239314989187" diaginertia="0.00019387374976747183 0.00019387374976747183 1.375387608620981e-05"/>
        <geom name="RH_thigh" type="capsule" fromto="0 0 0 0 0 -0.0902341980645737" size="0.012" rgba="0.3 0.3 0.35 1"/>
        <body name="RH_shank" pos="0 0 -0.0902341980645737">
          <joint name="RH_knee" type="slide" axis="0 0 -1" range="0 0.2"/>
          <inertial pos="0 0 0" mass="0.3209013053634924" diaginertia="2.8085231308697713e-05 2.8085231308697713e-05 2.8085231308697713e-05"/>
          <geom name="RH_mass" type="sphere" size="0.015" rgba="0.3 0.3 0.35 1"/>
          <geom name="RH_foot" type="sphere" size="0.01" rgba="0.2 0.8 0.4 1"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- The contacts that matter: each foot with the floor. Foot solref (0.0434 s, damping ratio
       1.546): a softer contact than the walk-trot body's (0.0214, 1.595); friction (1.1769, 1.1769,
       0.005, 0.0001, 0.0001).
       No trunk-floor pair: the trunk only meets the floor in a fall, and a fall ends the
       set's gait (it is flagged); quadgait.sim detects it from the box's lowest corner.
       The box-plane pair cost 4 of 8 contacts: without it a rollout ran 1.23x as fast, with
       the same gait names, falls and speeds on the reference sweep (experiments/reference_check.py). -->
  <contact>
    <pair name="LF_floor" geom1="floor" geom2="LF_foot" condim="3" solref="0.04337577665723286 1.5455965048011517" friction="1.1769 1.1769 0.005 0.0001 0.0001"/>
    <pair name="LH_floor" geom1="floor" geom2="LH_foot" condim="3" solref="0.04337577665723286 1.5455965048011517" friction="1.1769 1.1769 0.005 0.0001 0.0001"/>
    <pair name="RF_floor" geom1="floor" geom2="RF_foot" condim="3" solref="0.04337577665723286 1.5455965048011517" friction="1.1769 1.1769 0.005 0.0001 0.0001"/>
    <pair name="RH_floor" geom1="floor" geom2="RH_foot" condim="3" solref="0.04337577665723286 1.5455965048011517" friction="1.1769 1.1769 0.005 0.0001 0.0001"/>
  </contact>

  <actuator>
    <motor name="LF_hip" joint="LF_hip"/>
    <motor name="LH_hip" joint="LH_hip"/>
    <motor name="RF_hip" joint="RF_hip"/>
    <motor name="RH_hip" joint="RH_hip"/>
    <motor name="LF_knee" joint="LF_knee"/>
    <motor name="LH_knee" joint="LH_knee"/>
    <motor name="RF_knee" joint="RF_knee"/>
    <motor name="RH_knee" joint="RH_knee"/>
  </actuator>

  <keyframe>
    <!-- Start: trunk level at z = 0.2302 m, hips at 0 rad, linear joints at 0.13 m (= l_d.st). -->
    <key name="home" qpos="0 0 0.2302341980645737 1 0 0 0  0 0.13  0 0.13  0 0.13  0 0.13"/>
  </keyframe>
</mujoco>
