<!--
  The twelve legs of the insect-like robot (section 3.2, Fig. 13), included by insect.xml and
  insect_goal.xml inside the torso body. Leg i sits on the rim (radius 0.20 m) at azimuth
  30 i degrees; its frame is turned by that azimuth, so local x points radially out and local y
  along the rim. The hinge axis is local y (tangent to the rim): the leg swings in the vertical
  plane through the body centre (radial swing; FEASIBILITY.md found tangential swing mostly spins
  the robot). Positive hip angle swings the foot inward. The leg is a capsule 0.15 m long,
  splayed 0.18 rad outward from vertical so the stance is wider than the body.
  Generated once by a small loop; edit the numbers here.
-->
<mujoco>
      <body name="leg0" pos="0.20000 0.00000 0" euler="0 0 0.000000">
        <joint name="hip0" class="hip"/>
        <geom name="leg0" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg1" pos="0.17321 0.10000 0" euler="0 0 0.523599">
        <joint name="hip1" class="hip"/>
        <geom name="leg1" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg2" pos="0.10000 0.17321 0" euler="0 0 1.047198">
        <joint name="hip2" class="hip"/>
        <geom name="leg2" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg3" pos="0.00000 0.20000 0" euler="0 0 1.570796">
        <joint name="hip3" class="hip"/>
        <geom name="leg3" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg4" pos="-0.10000 0.17321 0" euler="0 0 2.094395">
        <joint name="hip4" class="hip"/>
        <geom name="leg4" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg5" pos="-0.17321 0.10000 0" euler="0 0 2.617994">
        <joint name="hip5" class="hip"/>
        <geom name="leg5" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg6" pos="-0.20000 0.00000 0" euler="0 0 3.141593">
        <joint name="hip6" class="hip"/>
        <geom name="leg6" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg7" pos="-0.17321 -0.10000 0" euler="0 0 3.665191">
        <joint name="hip7" class="hip"/>
        <geom name="leg7" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg8" pos="-0.10000 -0.17321 0" euler="0 0 4.188790">
        <joint name="hip8" class="hip"/>
        <geom name="leg8" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg9" pos="-0.00000 -0.20000 0" euler="0 0 4.712389">
        <joint name="hip9" class="hip"/>
        <geom name="leg9" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg10" pos="0.10000 -0.17321 0" euler="0 0 5.235988">
        <joint name="hip10" class="hip"/>
        <geom name="leg10" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
      <body name="leg11" pos="0.17321 -0.10000 0" euler="0 0 5.759587">
        <joint name="hip11" class="hip"/>
        <geom name="leg11" class="leg" fromto="0 0 0 0.02685 0 -0.14758"/>
      </body>
</mujoco>
