<!-- The MuJoCo peer of tasks/ballbalance (benchmarks/ballbalance_bench.cpp): IsaacGymEnvs'
     balance_bot morphology as tasks/ballbalance.hpp builds it (tray cylinder r 0.5 h 0.02 density 100;
     three legs of two capsules r 0.02, 0.36 m, density 1000, the upper legs from 1 cm under the rim
     inward and down at 45 deg, the lower legs outward and down to the feet; passive hips +-45 deg,
     knees -70 .. 90 deg with a position actuator kp 4000 and joint damping 100), each foot held to
     its world point by a connect constraint, a ball r 0.1 density 200 that touches the tray and the
     legs (friction 1) while the robot's parts do not touch each other. Physics step 0.005 s, stepped
     twice per 0.01 s control step (as the Bullet model); MuJoCo's default solver (Newton, pyramidal
     cones). MuJoCo 2.2.2's position actuator is an explicit spring; its joint damping is implicit
     in the Euler integrator. Written for this benchmark from robots.md's numbers. -->
<mujoco model="ballbalance_peer">
  <compiler inertiafromgeom="true" angle="degree"/>
  <option timestep="0.005" gravity="0 0 -9.81"/>
  <default>
    <joint limited="true"/>
    <geom condim="3" friction="1 0.005 0.0001" density="1000" contype="1" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="tray" pos="0 0 0.559117">
      <freejoint name="root"/>
      <geom name="tray" type="cylinder" size="0.5 0.01" density="100"/>
      <body name="upper_leg0" pos="0 0 0">
        <joint name="hip0" type="hinge" pos="0.400000 0.000000 -0.030000" axis="-0.000000 1.000000 0" range="-45 45"/>
        <geom type="capsule" fromto="0.400000 0.000000 -0.030000 0.145442 0.000000 -0.284558" size="0.02"/>
        <body name="lower_leg0" pos="0 0 0">
          <joint name="knee0" type="hinge" pos="0.145442 0.000000 -0.284558" axis="-0.000000 1.000000 0" range="-70 90" damping="100"/>
          <geom type="capsule" fromto="0.145442 0.000000 -0.284558 0.400000 0.000000 -0.539117" size="0.02"/>
          <site name="foot0" pos="0.400000 0.000000 -0.539117"/>
        </body>
      </body>
      <body name="upper_leg1" pos="0 0 0">
        <joint name="hip1" type="hinge" pos="-0.200000 0.346410 -0.030000" axis="-0.866025 -0.500000 0" range="-45 45"/>
        <geom type="capsule" fromto="-0.200000 0.346410 -0.030000 -0.072721 0.125956 -0.284558" size="0.02"/>
        <body name="lower_leg1" pos="0 0 0">
          <joint name="knee1" type="hinge" pos="-0.072721 0.125956 -0.284558" axis="-0.866025 -0.500000 0" range="-70 90" damping="100"/>
          <geom type="capsule" fromto="-0.072721 0.125956 -0.284558 -0.200000 0.346410 -0.539117" size="0.02"/>
          <site name="foot1" pos="-0.200000 0.346410 -0.539117"/>
        </body>
      </body>
      <body name="upper_leg2" pos="0 0 0">
        <joint name="hip2" type="hinge" pos="-0.200000 -0.346410 -0.030000" axis="0.866025 -0.500000 0" range="-45 45"/>
        <geom type="capsule" fromto="-0.200000 -0.346410 -0.030000 -0.072721 -0.125956 -0.284558" size="0.02"/>
        <body name="lower_leg2" pos="0 0 0">
          <joint name="knee2" type="hinge" pos="-0.072721 -0.125956 -0.284558" axis="0.866025 -0.500000 0" range="-70 90" damping="100"/>
          <geom type="capsule" fromto="-0.072721 -0.125956 -0.284558 -0.200000 -0.346410 -0.539117" size="0.02"/>
          <site name="foot2" pos="-0.200000 -0.346410 -0.539117"/>
        </body>
      </body>
    </body>
    <body name="ball" pos="0 0 2">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="0.1" density="200" contype="0" conaffinity="1"/>
    </body>
  </worldbody>
  <equality>
    <connect body1="lower_leg0" anchor="0.400000 0.000000 -0.539117"/>
    <connect body1="lower_leg1" anchor="-0.200000 0.346410 -0.539117"/>
    <connect body1="lower_leg2" anchor="-0.200000 -0.346410 -0.539117"/>
  </equality>
  <actuator>
    <position joint="knee0" kp="4000"/>
    <position joint="knee1" kp="4000"/>
    <position joint="knee2" kp="4000"/>
  </actuator>
</mujoco>
