<!--
  The goal-directed insect (section 3.2.3, Fig. 15): mjcf/insect.xml plus a weight on a hinge
  above the body centre and, per leg, a lock actuator that freezes it. What the controller does
  with them is in cmsweep/goal.py; the [goal] table of insect_goal.toml sets the goal.
-->
<mujoco model="insect_goal">
  <compiler angle="radian" autolimits="true"/>

  <!-- 0.0025 s step, a quarter of the paper's 0.01 s: at 0.01 s MuJoCo's contacts gave another gait
       (the walking speed grows by half at each halving of the step down to 0.0025 s, then by 8 %;
       docs/model.md, "Time step"). implicitfast integrates the hip springs and damping implicitly.
       Elliptic friction cones (Coulomb's cone, not MuJoCo's default pyramid): with the pyramid
       MJX 3.17 left MuJoCo C by 0.04-0.13 rad/s in qvel within one 0.01 s step in contact;
       with the elliptic cone by 7.6e-6 (measured, docs/model.md, "The insect robot").
       Line search capped at 20 steps (MuJoCo's default 50): MuJoCo C's line search ends within 20
       here (Fig. 14 setup, 8 ICs x 30 chaos steps: x, y within 3.4e-10 m of the default's), while
       MJX under vmap runs every one of the ls_iterations in every solver iteration, so the cap made
       the MJX insect 1.69x faster on the CPU (docs/performance.md, "Tuning"). Newton's iterations stay at 100:
       contacts need them (a cap of 4 moved x, y by 7 mm within 5 chaos steps). -->
  <option timestep="0.0025" integrator="implicitfast" gravity="0 0 -9.81" cone="elliptic" ls_iterations="20"/>

  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.7 0.7 0.7" specular="0.1 0.1 0.1"/>
  </visual>

  <default>
    <!-- Contacts: only leg-floor and body-floor. Floor contype 1 / conaffinity 2, robot geoms
         contype 2 / conaffinity 1: a robot geom meets the floor, never another robot geom (legs
         cannot reach each other; filtering these pairs keeps MJX's contact set small).
         friction 0.1 is the paper's mu; condim 3 (sliding friction, no torsional). -->
    <geom contype="2" conaffinity="1" condim="3" friction="0.1 0.005 0.0001"/>
    <default class="hip">
      <!-- K = 1.0 N m / rad (Table 3): the two springs of Fig. 13 act as one rotational spring
           about the hip, springref 0 (leg at rest pointing down and out).
           theta_lim = 0.8 rad (Table 3). damping 0.011 N m s / rad and armature 0.0025 kg m^2:
           with the leg's own inertia about the hip the natural frequency is about 18 rad/s,
           omega Tc ~ 3 (FEASIBILITY.md: the loop stays alive only for omega Tc ~ 2-3.5). -->
      <joint type="hinge" axis="0 1 0" stiffness="1.0" springref="0" damping="0.011" armature="0.0025"
             range="-0.8 0.8"/>
      <!-- m of eq. (8) is the hip torque tau (N m); +-2 N m never binds with Table 3's gains. -->
      <motor ctrlrange="-2 2" gear="1"/>
    </default>
    <default class="lock">
      <!-- kp 8 N m / rad, kd 0.16 N m s / rad: the frozen leg settles within one chaos step and
           holds against the kicks of the others. Chosen by the goal search with the weight below
           (docs/reproduction.md, "The goal-directed robot"): kp 4 reached the goal in 0/32 ICs with the 1.5 kg
           weight, kp 8 in 29/32. -->
      <general ctrlrange="0 1" gaintype="affine" gainprm="0 -8 -0.16" biastype="none"/>
    </default>
    <default class="leg">
      <geom type="capsule" size="0.01" mass="0.067" rgba="0.35 0.35 0.4 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.1" contype="1" conaffinity="2" rgba="0.3 0.35 0.3 1"/>
    <!-- The goal disc for rendering only (a site: no mass, no contacts, no effect on the physics).
         The controller reads the goal from insect_goal.toml's [goal] (xy, radius), not from here. -->
    <site name="goal" type="cylinder" pos="-5 -5 0.001" size="0.5 0.001" rgba="0.9 0.2 0.2 0.5"/>
    <!-- The disc body: radius 0.20 m, 0.02 m thick, 0.47 kg, free on the plane; it starts 0.158 m
         up, its feet just touching the floor (legs 0.1476 m high plus the 0.01 m capsule radius). -->
    <body name="torso" pos="0 0 0.158">
      <freejoint name="root"/>
      <geom name="torso" type="cylinder" size="0.2 0.01" mass="0.47" rgba="0.7 0.5 0.3 1"/>
      <include file="insect_legs.xml"/>
      <!-- Fig. 15: a weight on an arm, on a hinge above the body centre turning about z without
           limit. Hinge angle 0 puts the weight over the leg at azimuth 0 (torso +x). 1.5 kg at
           0.12 m (the robot without it: 1.28 kg): it moves the centre of mass 6.5 cm toward the
           rim, loading the legs on the weight's side (the legs opposite the goal) more than the
           others. The paper gives no mass; the goal search (analysis/insect_search_goal_*.csv)
           chose it: 0.25 kg moved the robot toward the goal at about 0.01 m/s (0/32 reached in
           300 s), 1.5 kg with 2 frozen legs reached it in 29/32 (seeds 32-63) and 28/32 (seeds
           64-95, not used in the choice). No contacts. -->
      <body name="weight_arm" pos="0 0 0.03">
        <joint name="weight_hinge" type="hinge" axis="0 0 1" damping="0.05" limited="false"/>
        <geom name="weight_rod" type="capsule" fromto="0 0 0 0.12 0 0" size="0.004" mass="0.005"
              contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1"/>
        <geom name="weight" type="sphere" pos="0.12 0 0" size="0.03" mass="1.5" contype="0" conaffinity="0"
              rgba="0.8 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="tau0" joint="hip0" class="hip"/>
    <motor name="tau1" joint="hip1" class="hip"/>
    <motor name="tau2" joint="hip2" class="hip"/>
    <motor name="tau3" joint="hip3" class="hip"/>
    <motor name="tau4" joint="hip4" class="hip"/>
    <motor name="tau5" joint="hip5" class="hip"/>
    <motor name="tau6" joint="hip6" class="hip"/>
    <motor name="tau7" joint="hip7" class="hip"/>
    <motor name="tau8" joint="hip8" class="hip"/>
    <motor name="tau9" joint="hip9" class="hip"/>
    <motor name="tau10" joint="hip10" class="hip"/>
    <motor name="tau11" joint="hip11" class="hip"/>
    <!-- Freezing a leg (Fig. 15, step 4): lock i pulls hip i to 0 with a PD torque
         ctrl * (-kp theta - kd theta_dot), so ctrl 1 freezes the leg and ctrl 0 leaves it free. -->
    <general name="lock0" joint="hip0" class="lock"/>
    <general name="lock1" joint="hip1" class="lock"/>
    <general name="lock2" joint="hip2" class="lock"/>
    <general name="lock3" joint="hip3" class="lock"/>
    <general name="lock4" joint="hip4" class="lock"/>
    <general name="lock5" joint="hip5" class="lock"/>
    <general name="lock6" joint="hip6" class="lock"/>
    <general name="lock7" joint="hip7" class="lock"/>
    <general name="lock8" joint="hip8" class="lock"/>
    <general name="lock9" joint="hip9" class="lock"/>
    <general name="lock10" joint="hip10" class="lock"/>
    <general name="lock11" joint="hip11" class="lock"/>
    <!-- The weight's hinge servo: the robot turns the weight to the side opposite the goal. -->
    <position name="weight_servo" joint="weight_hinge" kp="2.0" kv="0.2" ctrllimited="false"/>
  </actuator>
</mujoco>
