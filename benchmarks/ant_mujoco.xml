<!-- The MuJoCo peer of tasks/ant (benchmarks/ant_bench.cpp): IsaacGymEnvs' nv_ant.xml morphology
     (torso sphere + 4 aux capsules, 4 legs of 2 capsules, 8 hinges with nv_ant's axes and ranges,
     density 5, joint damping 0.1, armature 0.01, motor gear 15), on a plane, friction 1, self-collision
     off (ant geoms contype 1 / conaffinity 0, the floor contype 0 / conaffinity 1), exactly as the
     Bullet model. Physics step 1/120 s, stepped twice per 1/60 s control step; MuJoCo's default
     solver settings (Newton, pyramidal cones, 100 iterations, tolerance 1e-8). -->
<mujoco model="ant_peer">
  <compiler inertiafromgeom="true" angle="degree"/>
  <option timestep="0.008333333333333333" gravity="0 0 -9.81"/>
  <default>
    <joint armature="0.01" damping="0.1" limited="true"/>
    <geom condim="3" density="5.0" friction="1 0.005 0.0001" contype="1" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.25" contype="0" conaffinity="1"/>
    <body name="torso" pos="0 0 0.44">
      <freejoint name="root"/>
      <geom name="torso_geom" type="sphere" size="0.25"/>
      <geom fromto="0 0 0 0.2 0.2 0" size="0.08" type="capsule"/>
      <geom fromto="0 0 0 -0.2 0.2 0" size="0.08" type="capsule"/>
      <geom fromto="0 0 0 -0.2 -0.2 0" size="0.08" type="capsule"/>
      <geom fromto="0 0 0 0.2 -0.2 0" size="0.08" type="capsule"/>
      <body name="front_left_leg" pos="0.2 0.2 0">
        <joint name="hip_1" type="hinge" axis="0 0 1" range="-40 40"/>
        <geom fromto="0 0 0 0.2 0.2 0" size="0.08" type="capsule"/>
        <body name="front_left_foot" pos="0.2 0.2 0">
          <joint name="ankle_1" type="hinge" axis="-1 1 0" range="30 100"/>
          <geom fromto="0 0 0 0.4 0.4 0" size="0.08" type="capsule"/>
        </body>
      </body>
      <body name="front_right_leg" pos="-0.2 0.2 0">
        <joint name="hip_2" type="hinge" axis="0 0 1" range="-40 40"/>
        <geom fromto="0 0 0 -0.2 0.2 0" size="0.08" type="capsule"/>
        <body name="front_right_foot" pos="-0.2 0.2 0">
          <joint name="ankle_2" type="hinge" axis="1 1 0" range="-100 -30"/>
          <geom fromto="0 0 0 -0.4 0.4 0" size="0.08" type="capsule"/>
        </body>
      </body>
      <body name="left_back_leg" pos="-0.2 -0.2 0">
        <joint name="hip_3" type="hinge" axis="0 0 1" range="-40 40"/>
        <geom fromto="0 0 0 -0.2 -0.2 0" size="0.08" type="capsule"/>
        <body name="left_back_foot" pos="-0.2 -0.2 0">
          <joint name="ankle_3" type="hinge" axis="-1 1 0" range="-100 -30"/>
          <geom fromto="0 0 0 -0.4 -0.4 0" size="0.08" type="capsule"/>
        </body>
      </body>
      <body name="right_back_leg" pos="0.2 -0.2 0">
        <joint name="hip_4" type="hinge" axis="0 0 1" range="-40 40"/>
        <geom fromto="0 0 0 0.2 -0.2 0" size="0.08" type="capsule"/>
        <body name="right_back_foot" pos="0.2 -0.2 0">
          <joint name="ankle_4" type="hinge" axis="1 1 0" range="30 100"/>
          <geom fromto="0 0 0 0.4 -0.4 0" size="0.08" type="capsule"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="hip_1" gear="15" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="ankle_1" gear="15" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="hip_2" gear="15" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="ankle_2" gear="15" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="hip_3" gear="15" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="ankle_3" gear="15" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="hip_4" gear="15" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="ankle_4" gear="15" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
