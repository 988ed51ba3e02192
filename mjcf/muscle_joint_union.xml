<!--
  The union of the muscle-joint body and its two fibre variants of section 3.1.4 (Fig. 8): the
  muscle-joint body (12 fibres, muscle_joint.xml) with the 12 askew fibres of muscle_joint_askew.xml
  and the 4 disproportionate fibres of muscle_joint_disproportionate.xml, each with its own sites,
  tendon and muscle as written there; everything else is the muscle-joint body unchanged (see its
  comments). It is no body of the paper. One batch on it runs instances of all three bodies
  (muscle_joint_union.toml, [union]): an instance's fibres that its own body lacks are given no
  force (model.body_fields, "union.member"), and its elements are its own body's.
-->
<mujoco model="muscle_joint_union">
  <!-- angles in radians everywhere: the 0.5 rad joint limit is written as 0.5 -->
  <compiler angle="radian" autolimits="true"/>

  <!-- Physics step 0.005 s, half the paper's ODE step (0.01): at 0.01 the verdicts of stronger,
       lighter bodies change when the step is halved (Fig. 5 from 27/32 ICs to 0/32 for the best body
       of a search), while 0.005 and 0.0025 give the same verdicts (docs/model.md, "Time step"). implicitfast
       integrates the joint damping implicitly; the explicit Euler integrator lost the ordered regimes in the
       feasibility search. Gravity is off: the body is a horizontal-table muscle joint whose
       motion is set by the muscles alone (with F0 ~ 100 N the gravity torque on the 0.13 kg link
       is about 3 % of one muscle's torque, but it biases every run toward the joint limit). -->
  <!-- Solver: at most 4 Newton iterations and 8 line-search steps (MuJoCo defaults 100 / 50). The
       only constraints are the joint's cone limits; Newton converges within 4 iterations here (MJX
       against MuJoCo C on Fig. 4 differs by the same amounts with 20), and with the single limit of
       a ball joint MJX gave bitwise the same 310-step trajectories 1.42x faster on CPU than with
       MuJoCo's defaults (docs/performance.md, "Tuning"). -->
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 0" iterations="4" ls_iterations="8"/>

  <!-- rendering only (python -m cmsweep render): a brighter headlight -->
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.7 0.7 0.7" specular="0.1 0.1 0.1"/>
  </visual>

  <default>
    <!-- No contacts in this body: the links never touch (fibres are tendons, not geoms). -->
    <geom contype="0" conaffinity="0"/>
    <site size="0.006"/>
    <!-- Muscle parameters (MuJoCo's Hill-type model, actuator shortcut "muscle"):
         force 105.7 N peak isometric force F0 (sets the tension-sensor scale, see
         muscle_joint.toml);
         range (0.9, 1.1): the operating range of normalised length mapped onto the fibre's
         length range; narrower than MuJoCo's default (0.75, 1.05) so that the force-length curve
         varies little over the 0.5 rad cone and the tension follows the activation;
         timeconst (4.4 ms, 17.6 ms) activation / deactivation: the muscle follows its command
         within one chaos step (Tc = 0.21 s);
         lmin, lmax, vmax, fpmax, fvmax: the force-length, force-velocity and passive-force
         curve shapes;
         ctrlrange (0, 1): the command m of eq. (8) is an activation level, so values of m
         outside [0, 1] saturate (MuJoCo clamps ctrl to this range on both backends). -->
    <muscle ctrlrange="0 1" force="105.7" range="0.9 1.1" lmin="0.5" lmax="1.6" vmax="2.9"
            fpmax="0.617" fvmax="1.2" timeconst="0.0044 0.0176"/>
  </default>

  <worldbody>
    <!-- Base link: cylinder 0.2 m long, radius 0.05 m, welded to the world (no joint). The
         fibres' base ends sit on a collar of radius 0.064 m just below the joint. -->
    <body name="base">
      <geom name="base" type="cylinder" fromto="0 0 -0.2 0 0 -0.0067" size="0.05" rgba="0.5 0.5 0.55 1"/>
      <geom name="base_collar" type="cylinder" fromto="0 0 -0.0087 0 0 -0.0047" size="0.064" mass="0" rgba="0.4 0.4 0.45 1"/>
      <site name="b0"  pos=" 0.06400  0.00000 -0.0067"/>
      <site name="b1"  pos=" 0.05543  0.03200 -0.0067"/>
      <site name="b2"  pos=" 0.03200  0.05543 -0.0067"/>
      <site name="b3"  pos=" 0.00000  0.06400 -0.0067"/>
      <site name="b4"  pos="-0.03200  0.05543 -0.0067"/>
      <site name="b5"  pos="-0.05543  0.03200 -0.0067"/>
      <site name="b6"  pos="-0.06400  0.00000 -0.0067"/>
      <site name="b7"  pos="-0.05543 -0.03200 -0.0067"/>
      <site name="b8"  pos="-0.03200 -0.05543 -0.0067"/>
      <site name="b9"  pos=" 0.00000 -0.06400 -0.0067"/>
      <site name="b10" pos=" 0.03200 -0.05543 -0.0067"/>
      <site name="b11" pos=" 0.05543 -0.03200 -0.0067"/>
      <site name="bd0" pos="-0.03896 0.05077 -0.0067"/>
      <site name="bd1" pos="-0.05077 0.03896 -0.0067"/>
      <site name="bd2" pos="0.03896 -0.05077 -0.0067"/>
      <site name="bd3" pos="0.05077 -0.03896 -0.0067"/>
    </body>

    <!-- Upper link: cylinder 0.369 m long, radius 0.04 m, 0.134 kg, on a universal joint at the
         origin. It is light so that, driven by ~40 N fibres, it settles within one chaos step;
         a 1.4x heavier link lost the tension-feedback order in the feasibility search.
         The fibres attach to a flange (radius 0.145 m) 0.251 m above the joint: the wide
         attachment gives the fibres a moment arm large enough that co-contraction holds the link
         upright instead of tipping it onto the joint limit. The flange is modelled massless: a
         flange of only 0.005 kg (+5 % moment of inertia) took the tension-feedback order from
         7/10 seeds to 1/10 (docs/model.md, "The muscle-joint body"). -->
    <body name="upper">
      <!-- "It can be bent in any direction within the limit of 0.5 rad": a universal joint, two
           hinges about x and y, so the link bends in any direction and does not twist about its
           own axis (the paper is silent on twist; a ball joint's limit would cap bend and twist
           together). Its bend is limited to a 0.5 rad cone by the tendons cone0..cone15 below.
           Damping 0.24 N m s/rad per axis stands for the joint's and the tissue's viscous losses. -->
      <joint name="bend_x" type="hinge" axis="1 0 0" damping="0.24"/>
      <joint name="bend_y" type="hinge" axis="0 1 0" damping="0.24"/>
      <geom name="upper" type="cylinder" fromto="0 0 0 0 0 0.369" size="0.04" mass="0.134" rgba="0.8 0.6 0.3 1"/>
      <geom name="flange" type="cylinder" fromto="0 0 0.249 0 0 0.253" size="0.145" mass="0" rgba="0.7 0.5 0.25 1"/>
      <site name="t0"  pos=" 0.14500  0.00000 0.251"/>
      <site name="t1"  pos=" 0.12557  0.07250 0.251"/>
      <site name="t2"  pos=" 0.07250  0.12557 0.251"/>
      <site name="t3"  pos=" 0.00000  0.14500 0.251"/>
      <site name="t4"  pos="-0.07250  0.12557 0.251"/>
      <site name="t5"  pos="-0.12557  0.07250 0.251"/>
      <site name="t6"  pos="-0.14500  0.00000 0.251"/>
      <site name="t7"  pos="-0.12557 -0.07250 0.251"/>
      <site name="t8"  pos="-0.07250 -0.12557 0.251"/>
      <site name="t9"  pos=" 0.00000 -0.14500 0.251"/>
      <site name="t10" pos=" 0.07250 -0.12557 0.251"/>
      <site name="t11" pos=" 0.12557 -0.07250 0.251"/>
      <!-- upper ends of the askew fibres: same ring as t{i}, a separate site each for clarity -->
      <site name="ta0" pos="0.12557 0.07250 0.251"/>
      <site name="ta1" pos="0.07250 0.12557 0.251"/>
      <site name="ta2" pos="0.00000 0.14500 0.251"/>
      <site name="ta3" pos="-0.07250 0.12557 0.251"/>
      <site name="ta4" pos="-0.12557 0.07250 0.251"/>
      <site name="ta5" pos="-0.14500 0.00000 0.251"/>
      <site name="ta6" pos="-0.12557 -0.07250 0.251"/>
      <site name="ta7" pos="-0.07250 -0.12557 0.251"/>
      <site name="ta8" pos="-0.00000 -0.14500 0.251"/>
      <site name="ta9" pos="0.07250 -0.12557 0.251"/>
      <site name="ta10" pos="0.12557 -0.07250 0.251"/>
      <site name="ta11" pos="0.14500 -0.00000 0.251"/>
      <site name="td0" pos="-0.08827 0.11504 0.251"/>
      <site name="td1" pos="-0.11504 0.08827 0.251"/>
      <site name="td2" pos="0.08827 -0.11504 0.251"/>
      <site name="td3" pos="0.11504 -0.08827 0.251"/>
    </body>
  </worldbody>

  <!-- Fibre i runs straight from base site b{i} to upper site t{i}, at azimuth 30 i degrees. -->
  <!-- The 0.5 rad cone: with hinge angles (ax, ay) the bend is arccos(cos ax cos ay), within 0.1 % of
       |(ax, ay)| up to 0.5 rad, so the cone is the disc |(ax, ay)| <= 0.5, here a regular polygon of
       16 faces (fixed tendons, each the hinge angles along one direction phi, limited to 0.5; the corners reach 2 % past). A
       spatial tendon along the axes would give the cone exactly, but its length is stationary at
       the upright pose, where MuJoCo takes a limit's inverse weight, which makes that limit hard
       and the closed loop's twin exponent explode. Stiff (the shortest time constant the 0.005 s
       step allows) and engaged from 0.35 rad (margin 0.15): the link swings at up to 20 rad/s, 0.1 rad
       a physics step, so a limit engaged only near 0.5 rad is crossed by that much before it acts.
       Engaged early it holds every claim's run within 0.5 rad at every physics step
       (analysis/results/joint_limit, docs/model.md); pushed against it by half the fibres the link rests at
       0.36-0.43 rad. -->
  <tendon>
    <fixed name="cone0" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-0.000000"/><joint joint="bend_y" coef="1.000000"/></fixed>
    <fixed name="cone1" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-0.382683"/><joint joint="bend_y" coef="0.923880"/></fixed>
    <fixed name="cone2" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-0.707107"/><joint joint="bend_y" coef="0.707107"/></fixed>
    <fixed name="cone3" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-0.923880"/><joint joint="bend_y" coef="0.382683"/></fixed>
    <fixed name="cone4" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-1.000000"/><joint joint="bend_y" coef="0.000000"/></fixed>
    <fixed name="cone5" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-0.923880"/><joint joint="bend_y" coef="-0.382683"/></fixed>
    <fixed name="cone6" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-0.707107"/><joint joint="bend_y" coef="-0.707107"/></fixed>
    <fixed name="cone7" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-0.382683"/><joint joint="bend_y" coef="-0.923880"/></fixed>
    <fixed name="cone8" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="-0.000000"/><joint joint="bend_y" coef="-1.000000"/></fixed>
    <fixed name="cone9" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="0.382683"/><joint joint="bend_y" coef="-0.923880"/></fixed>
    <fixed name="cone10" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="0.707107"/><joint joint="bend_y" coef="-0.707107"/></fixed>
    <fixed name="cone11" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="0.923880"/><joint joint="bend_y" coef="-0.382683"/></fixed>
    <fixed name="cone12" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="1.000000"/><joint joint="bend_y" coef="-0.000000"/></fixed>
    <fixed name="cone13" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="0.923880"/><joint joint="bend_y" coef="0.382683"/></fixed>
    <fixed name="cone14" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="0.707107"/><joint joint="bend_y" coef="0.707107"/></fixed>
    <fixed name="cone15" limited="true" range="-2 0.5" margin="0.15" solreflimit="0.01 1" solimplimit="0.95 0.99 0.001"><joint joint="bend_x" coef="0.382683"/><joint joint="bend_y" coef="0.923880"/></fixed>
  </tendon>

  <tendon>
    <spatial name="f0"  width="0.004"><site site="b0"/><site site="t0"/></spatial>
    <spatial name="f1"  width="0.004"><site site="b1"/><site site="t1"/></spatial>
    <spatial name="f2"  width="0.004"><site site="b2"/><site site="t2"/></spatial>
    <spatial name="f3"  width="0.004"><site site="b3"/><site site="t3"/></spatial>
    <spatial name="f4"  width="0.004"><site site="b4"/><site site="t4"/></spatial>
    <spatial name="f5"  width="0.004"><site site="b5"/><site site="t5"/></spatial>
    <spatial name="f6"  width="0.004"><site site="b6"/><site site="t6"/></spatial>
    <spatial name="f7"  width="0.004"><site site="b7"/><site site="t7"/></spatial>
    <spatial name="f8"  width="0.004"><site site="b8"/><site site="t8"/></spatial>
    <spatial name="f9"  width="0.004"><site site="b9"/><site site="t9"/></spatial>
    <spatial name="f10" width="0.004"><site site="b10"/><site site="t10"/></spatial>
    <spatial name="f11" width="0.004"><site site="b11"/><site site="t11"/></spatial>
    <spatial name="fa0" width="0.004"><site site="b0"/><site site="ta0"/></spatial>
    <spatial name="fa1" width="0.004"><site site="b1"/><site site="ta1"/></spatial>
    <spatial name="fa2" width="0.004"><site site="b2"/><site site="ta2"/></spatial>
    <spatial name="fa3" width="0.004"><site site="b3"/><site site="ta3"/></spatial>
    <spatial name="fa4" width="0.004"><site site="b4"/><site site="ta4"/></spatial>
    <spatial name="fa5" width="0.004"><site site="b5"/><site site="ta5"/></spatial>
    <spatial name="fa6" width="0.004"><site site="b6"/><site site="ta6"/></spatial>
    <spatial name="fa7" width="0.004"><site site="b7"/><site site="ta7"/></spatial>
    <spatial name="fa8" width="0.004"><site site="b8"/><site site="ta8"/></spatial>
    <spatial name="fa9" width="0.004"><site site="b9"/><site site="ta9"/></spatial>
    <spatial name="fa10" width="0.004"><site site="b10"/><site site="ta10"/></spatial>
    <spatial name="fa11" width="0.004"><site site="b11"/><site site="ta11"/></spatial>
    <spatial name="fd0" width="0.004"><site site="bd0"/><site site="td0"/></spatial>
    <spatial name="fd1" width="0.004"><site site="bd1"/><site site="td1"/></spatial>
    <spatial name="fd2" width="0.004"><site site="bd2"/><site site="td2"/></spatial>
    <spatial name="fd3" width="0.004"><site site="bd3"/><site site="td3"/></spatial>
  </tendon>

  <!-- One muscle per fibre. The length range of each fibre (which maps the muscle's normalised
       length and sets the length-sensor normalisation) is computed by MuJoCo's compiler over the
       joint's 0.5 rad cone (lengthrange mode "muscle"). -->
  <actuator>
    <muscle name="m0"  tendon="f0"/>
    <muscle name="m1"  tendon="f1"/>
    <muscle name="m2"  tendon="f2"/>
    <muscle name="m3"  tendon="f3"/>
    <muscle name="m4"  tendon="f4"/>
    <muscle name="m5"  tendon="f5"/>
    <muscle name="m6"  tendon="f6"/>
    <muscle name="m7"  tendon="f7"/>
    <muscle name="m8"  tendon="f8"/>
    <muscle name="m9"  tendon="f9"/>
    <muscle name="m10" tendon="f10"/>
    <muscle name="m11" tendon="f11"/>
    <muscle name="ma0" tendon="fa0"/>
    <muscle name="ma1" tendon="fa1"/>
    <muscle name="ma2" tendon="fa2"/>
    <muscle name="ma3" tendon="fa3"/>
    <muscle name="ma4" tendon="fa4"/>
    <muscle name="ma5" tendon="fa5"/>
    <muscle name="ma6" tendon="fa6"/>
    <muscle name="ma7" tendon="fa7"/>
    <muscle name="ma8" tendon="fa8"/>
    <muscle name="ma9" tendon="fa9"/>
    <muscle name="ma10" tendon="fa10"/>
    <muscle name="ma11" tendon="fa11"/>
    <muscle name="md0" tendon="fd0"/>
    <muscle name="md1" tendon="fd1"/>
    <muscle name="md2" tendon="fd2"/>
    <muscle name="md3" tendon="fd3"/>
  </actuator>
</mujoco>
