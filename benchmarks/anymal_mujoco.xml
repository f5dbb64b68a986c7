<!-- The MuJoCo peer of tasks/anymal (benchmarks/anymal_bench.cpp), generated from the same
     numbers as tasks/anymal/anymal.hpp (reference/robots.md section 5): ANYmal C after collapsing fixed
     joints, 13 bodies with their masses, centres of mass and full inertia tensors (base axes, zero pose),
     12 hinges in IsaacGym's order (HAA about x, HFE and KFE about y), the collision primitives with
     every cylinder a capsule of the same radius and straight length, self-collision off (robot geoms
     contype 1 / conaffinity 0, the floor 0 / 1), friction 1. Drives: position actuators kp 85 with
     joint damping 2 (MuJoCo's Euler integrator treats joint damping implicitly), forces limited to
     80 N m. Physics step 0.01 s, two per 0.02 s control step; MuJoCo's default solver settings. -->
<mujoco model="anymal_c_peer">
  <compiler angle="radian"/>
  <option timestep="0.01" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" damping="2" limited="false"/>
    <geom condim="3" friction="1 0.005 0.0001" contype="1" conaffinity="0"/>
    <position kp="85" forcelimited="true" forcerange="-80 80"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.25" contype="0" conaffinity="1"/>
    <body name="base" pos="0 0 0.62">
      <freejoint name="root"/>
      <inertial pos="-0.017794 -0.000178 0.008504" mass="26.3732" fullinertia="0.21671 1.7852 1.8337 0.009224 0.05893 -0.000164"/>
      <geom type="box" size="0.29 0.07 0.09" pos="0 0 0"/>
      <geom type="capsule" size="0.09" fromto="0.145 0.07 0 0.29 0.07 0"/>
      <geom type="capsule" size="0.09" fromto="0.145 -0.07 0 0.29 -0.07 0"/>
      <geom type="capsule" size="0.09" fromto="-0.29 0.07 0 -0.145 0.07 0"/>
      <geom type="capsule" size="0.09" fromto="-0.29 -0.07 0 -0.145 -0.07 0"/>
      <geom type="box" size="0.055 0.07 0.09" pos="0.4695 0 0"/>
      <geom type="capsule" size="0.09" fromto="0.4145 0.07 0 0.5245 0.07 0"/>
      <geom type="capsule" size="0.09" fromto="0.4145 -0.07 0 0.5245 -0.07 0"/>
      <geom type="box" size="0.055 0.07 0.09" pos="-0.4695 0 0"/>
      <geom type="capsule" size="0.09" fromto="-0.5245 0.07 0 -0.4145 0.07 0"/>
      <geom type="capsule" size="0.09" fromto="-0.5245 -0.07 0 -0.4145 -0.07 0"/>
      <geom type="capsule" size="0.07" fromto="-0.364 0 0.0735 -0.364 0 0.1935"/>
      <body name="LF_HIP" pos="0.2999 0.104 0">
        <joint name="LF_HAA" axis="1 0 0" limited="true" range="-0.72 0.49"/>
        <inertial pos="0.056661 0.017394 -0.000461" mass="2.781" fullinertia="0.0032955 0.0049383 0.005833 -4.453e-05 -9.791e-05 0.0001358"/>
        <geom type="capsule" size="0.05" fromto="0.0599 -0.05619 0 0.0599 0.08381 0"/>
        <body name="LF_THIGH" pos="0.0599 0.08381 0">
          <joint name="LF_HFE" axis="0 1 0"/>
          <inertial pos="-4.6e-05 0.030815 -0.245696" mass="3.071" fullinertia="0.029904 0.029564 0.0048611 -4.429e-05 -9.448e-05 0.004142"/>
          <geom type="capsule" size="0.065" fromto="0 6.93889e-18 0 0 0.08 0"/>
          <geom type="box" size="0.0375 0.03 0.141314" pos="0 0.03 -0.141314"/>
          <geom type="capsule" size="0.05" fromto="0 -0.0397 -0.285 0 0.1003 -0.285"/>
          <body name="LF_SHANK" pos="0 0.1003 -0.285">
            <joint name="LF_KFE" axis="0 1 0"/>
            <inertial pos="0.061253 0.005462 -0.08066" mass="0.58842" fullinertia="0.0088104 0.010161 0.0015498 5.357e-05 0.001819 -2.266e-05"/>
            <geom type="capsule" size="0.0175" fromto="0.08795 0.01305 -0.310237 0.08795 0.01305 -0.027733"/>
            <geom type="sphere" size="0.03" pos="0.08795 0.01305 -0.31547"/>
          </body>
        </body>
      </body>
      <body name="LH_HIP" pos="-0.2999 0.104 0">
        <joint name="LH_HAA" axis="1 0 0" limited="true" range="-0.72 0.49"/>
        <inertial pos="-0.056763 0.017394 -0.000461" mass="2.781" fullinertia="0.0032955 0.0049401 0.0058348 -4.503e-05 -0.0001 0.0001358"/>
        <geom type="capsule" size="0.05" fromto="-0.0599 -0.05619 0 -0.0599 0.08381 0"/>
        <body name="LH_THIGH" pos="-0.0599 0.08381 0">
          <joint name="LH_HFE" axis="0 1 0"/>
          <inertial pos="-4.6e-05 0.030815 -0.245696" mass="3.071" fullinertia="0.029904 0.029564 0.0048611 -4.44e-05 -0.0001148 0.004142"/>
          <geom type="capsule" size="0.065" fromto="0 6.93889e-18 0 0 0.08 0"/>
          <geom type="box" size="0.0375 0.03 0.141314" pos="0 0.03 -0.141314"/>
          <geom type="capsule" size="0.05" fromto="0 -0.0397 -0.285 0 0.1003 -0.285"/>
          <body name="LH_SHANK" pos="0 0.1003 -0.285">
            <joint name="LH_KFE" axis="0 1 0"/>
            <inertial pos="-0.061253 0.005462 -0.08066" mass="0.58842" fullinertia="0.0088104 0.010161 0.0015498 -5.357e-05 -0.001819 -2.266e-05"/>
            <geom type="capsule" size="0.0175" fromto="-0.08795 0.01305 -0.310237 -0.08795 0.01305 -0.027733"/>
            <geom type="sphere" size="0.03" pos="-0.08795 0.01305 -0.31547"/>
          </body>
        </body>
      </body>
      <body name="RF_HIP" pos="0.2999 -0.104 0">
        <joint name="RF_HAA" axis="1 0 0" limited="true" range="-0.49 0.72"/>
        <inertial pos="0.056763 -0.017394 -0.000461" mass="2.781" fullinertia="0.0032955 0.0049401 0.0058348 -4.503e-05 0.0001 -0.0001358"/>
        <geom type="capsule" size="0.05" fromto="0.0599 -0.08381 0 0.0599 0.05619 0"/>
        <body name="RF_THIGH" pos="0.0599 -0.08381 0">
          <joint name="RF_HFE" axis="0 1 0"/>
          <inertial pos="4.6e-05 -0.030815 -0.245696" mass="3.071" fullinertia="0.029904 0.029564 0.0048611 -4.44e-05 0.0001148 -0.004142"/>
          <geom type="capsule" size="0.065" fromto="0 -0.08 0 0 -6.93889e-18 0"/>
          <geom type="box" size="0.0375 0.03 0.141314" pos="0 -0.03 -0.141314"/>
          <geom type="capsule" size="0.05" fromto="0 -0.1003 -0.285 0 0.0397 -0.285"/>
          <body name="RF_SHANK" pos="0 -0.1003 -0.285">
            <joint name="RF_KFE" axis="0 1 0"/>
            <inertial pos="0.061253 -0.005462 -0.08066" mass="0.58842" fullinertia="0.0088104 0.010161 0.0015498 -5.357e-05 0.001819 2.266e-05"/>
            <geom type="capsule" size="0.0175" fromto="0.08795 -0.01305 -0.310237 0.08795 -0.01305 -0.027733"/>
            <geom type="sphere" size="0.03" pos="0.08795 -0.01305 -0.31547"/>
          </body>
        </body>
      </body>
      <body name="RH_HIP" pos="-0.2999 -0.104 0">
        <joint name="RH_HAA" axis="1 0 0" limited="true" range="-0.49 0.72"/>
        <inertial pos="-0.056661 -0.017394 -0.000461" mass="2.781" fullinertia="0.0032955 0.0049383 0.005833 -4.453e-05 9.791e-05 -0.0001358"/>
        <geom type="capsule" size="0.05" fromto="-0.0599 -0.08381 0 -0.0599 0.05619 0"/>
        <body name="RH_THIGH" pos="-0.0599 -0.08381 0">
          <joint name="RH_HFE" axis="0 1 0"/>
          <inertial pos="4.6e-05 -0.030815 -0.245696" mass="3.071" fullinertia="0.029904 0.029564 0.0048611 -4.429e-05 9.448e-05 -0.004142"/>
          <geom type="capsule" size="0.065" fromto="0 -0.08 0 0 -6.93889e-18 0"/>
          <geom type="box" size="0.0375 0.03 0.141314" pos="0 -0.03 -0.141314"/>
          <geom type="capsule" size="0.05" fromto="0 -0.1003 -0.285 0 0.0397 -0.285"/>
          <body name="RH_SHANK" pos="0 -0.1003 -0.285">
            <joint name="RH_KFE" axis="0 1 0"/>
            <inertial pos="-0.061253 -0.005462 -0.08066" mass="0.58842" fullinertia="0.0088104 0.010161 0.0015498 5.357e-05 -0.001819 2.266e-05"/>
            <geom type="capsule" size="0.0175" fromto="-0.08795 -0.01305 -0.310237 -0.08795 -0.01305 -0.027733"/>
            <geom type="sphere" size="0.03" pos="-0.08795 -0.01305 -0.31547"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="LF_HAA" joint="LF_HAA"/>
    <position name="LF_HFE" joint="LF_HFE"/>
    <position name="LF_KFE" joint="LF_KFE"/>
    <position name="LH_HAA" joint="LH_HAA"/>
    <position name="LH_HFE" joint="LH_HFE"/>
    <position name="LH_KFE" joint="LH_KFE"/>
    <position name="RF_HAA" joint="RF_HAA"/>
    <position name="RF_HFE" joint="RF_HFE"/>
    <position name="RF_KFE" joint="RF_KFE"/>
    <position name="RH_HAA" joint="RH_HAA"/>
    <position name="RH_HFE" joint="RH_HFE"/>
    <position name="RH_KFE" joint="RH_KFE"/>
  </actuator>
</mujoco>
