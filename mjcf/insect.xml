<!--
  The insect-like robot of section 3.2 (Fig. 13): a disc body with 12 legs on its rim, each on a
  hinge held by springs of constant K and limited to +-theta_lim, driven by a torque motor; the
  chaos element of a leg reads its hip angle. Gravity and friction mu = 0.1.

  The paper gives no sizes or masses. Starting point: the best model of the feasibility search in
  shared/FEASIBILITY.md (disc r 0.20 m, 0.47 kg; legs 0.15 m, 0.067 kg; leg natural frequency
  near pi / Tc, which is what keeps the Type-C loop from freezing). Each choice is measured in the
  docs/model.md ("The insect robot").
-->
<mujoco model="insect">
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
    <default class="leg">
      <geom type="capsule" size="0.01" mass="0.067" rgba="0.35 0.35 0.4 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.1" contype="1" conaffinity="2" rgba="0.3 0.35 0.3 1"/>
    <!-- The disc body: radius 0.20 m, 0.02 m thick, 0.47 kg, free on the plane; it starts 0.158 m
         up, its feet just touching the floor (legs 0.1476 m high plus the 0.01 m capsule radius). -->
    <body name="torso" pos="0 0 0.158">
      <freejoint name="root"/>
      <geom name="torso" type="cylinder" size="0.2 0.01" mass="0.47" rgba="0.7 0.5 0.3 1"/>
      <include file="insect_legs.xml"/>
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
  </actuator>
</mujoco>
