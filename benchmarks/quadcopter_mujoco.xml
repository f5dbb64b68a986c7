<!-- The MuJoCo peer of tasks/quadcopter (benchmarks/quadcopter_bench.cpp): IsaacGymEnvs'
     generated quadcopter model as tasks/quadcopter.hpp builds it (chassis cylinder r 0.1 h 0.03
     density 50; four arms at 45, 135, 225, 315 deg: sphere r 0.01 density 200 at 0.1025 m with a
     pitch hinge, a rotor disc r 0.04 h 0.01 density 1000 0.0425 m further out with a roll hinge,
     all hinges +-30 deg with position actuators kp 1000), a thrust motor along each rotor's disc
     normal (site z), nothing colliding, no floor. Physics step 0.005 s, stepped twice per 0.01 s
     control step. One difference, for stability only: MuJoCo 2.2.2's position actuator is an
     explicit spring, and a 1000 N m/rad spring on a rotor of 2e-5 kg m^2 diverges at any step above
     ~0.3 ms, so the hinges carry armature 0.02 kg m^2 (the Bullet model needs none: its drives are
     implicit). Written for this benchmark from robots.md's numbers. -->
<mujoco model="quadcopter_peer">
  <compiler inertiafromgeom="true" angle="degree"/>
  <option timestep="0.005" gravity="0 0 -9.81"/>
  <default>
    <joint limited="true" armature="0.02"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="chassis" pos="0 0 1">
      <freejoint name="root"/>
      <geom type="cylinder" size="0.1 0.015" density="50"/>
      <body name="rotor_arm0" pos="0.072478 0.072478 0" euler="0 0 45.0">
        <joint name="rotor_pitch0" type="hinge" axis="0 1 0" range="-30 30"/>
        <geom type="sphere" size="0.01" density="200"/>
        <body name="rotor0" pos="0.0425 0 0">
          <joint name="rotor_roll0" type="hinge" axis="1 0 0" range="-30 30"/>
          <geom type="cylinder" size="0.04 0.005" density="1000"/>
          <site name="thrust0" pos="0 0 0"/>
        </body>
      </body>
      <body name="rotor_arm1" pos="-0.072478 0.072478 0" euler="0 0 135.0">
        <joint name="rotor_pitch1" type="hinge" axis="0 1 0" range="-30 30"/>
        <geom type="sphere" size="0.01" density="200"/>
        <body name="rotor1" pos="0.0425 0 0">
          <joint name="rotor_roll1" type="hinge" axis="1 0 0" range="-30 30"/>
          <geom type="cylinder" size="0.04 0.005" density="1000"/>
          <site name="thrust1" pos="0 0 0"/>
        </body>
      </body>
      <body name="rotor_arm2" pos="-0.072478 -0.072478 0" euler="0 0 225.0">
        <joint name="rotor_pitch2" type="hinge" axis="0 1 0" range="-30 30"/>
        <geom type="sphere" size="0.01" density="200"/>
        <body name="rotor2" pos="0.0425 0 0">
          <joint name="rotor_roll2" type="hinge" axis="1 0 0" range="-30 30"/>
          <geom type="cylinder" size="0.04 0.005" density="1000"/>
          <site name="thrust2" pos="0 0 0"/>
        </body>
      </body>
      <body name="rotor_arm3" pos="0.072478 -0.072478 0" euler="0 0 315.0">
        <joint name="rotor_pitch3" type="hinge" axis="0 1 0" range="-30 30"/>
        <geom type="sphere" size="0.01" density="200"/>
        <body name="rotor3" pos="0.0425 0 0">
          <joint name="rotor_roll3" type="hinge" axis="1 0 0" range="-30 30"/>
          <geom type="cylinder" size="0.04 0.005" density="1000"/>
          <site name="thrust3" pos="0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="rotor_pitch0" kp="1000"/>
    <position joint="rotor_roll0" kp="1000"/>
    <position joint="rotor_pitch1" kp="1000"/>
    <position joint="rotor_roll1" kp="1000"/>
    <position joint="rotor_pitch2" kp="1000"/>
    <position joint="rotor_roll2" kp="1000"/>
    <position joint="rotor_pitch3" kp="1000"/>
    <position joint="rotor_roll3" kp="1000"/>
    <motor site="thrust0" gear="0 0 1 0 0 0" ctrllimited="true" ctrlrange="0 2"/>
    <motor site="thrust1" gear="0 0 1 0 0 0" ctrllimited="true" ctrlrange="0 2"/>
    <motor site="thrust2" gear="0 0 1 0 0 0" ctrllimited="true" ctrlrange="0 2"/>
    <motor site="thrust3" gear="0 0 1 0 0 0" ctrllimited="true" ctrlrange="0 2"/>
  </actuator>
</mujoco>
