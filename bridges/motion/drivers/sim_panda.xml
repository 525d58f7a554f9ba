<!--
  sim_panda: a 7-DoF arm with the Franka Emika Panda's kinematics, for the motion
  bridge's simulated driver (``--driver sim-arm --arm panda``).

  Written for papac-net from Franka's published kinematic parameters (modified, Craig
  Denavit-Hartenberg; Franka Control Interface documentation, "Robot and interface
  specifications"), no meshes.  Each link body's frame is DH frame i, reached from frame
  i-1 by Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i): the body sits at
  (a, -sin(alpha) d, cos(alpha) d) turned by Rx(alpha) and its joint is a hinge about
  its own z at its origin.

      i   a_{i-1} (m)   d_i (m)   alpha_{i-1}
      1   0             0.333     0
      2   0             0         -pi/2
      3   0             0.316     pi/2
      4   0.0825        0         pi/2
      5   -0.0825       0.384     -pi/2
      6   0             0         pi/2
      7   0.088         0         pi/2
      F   0             0.107     0          (the "flange" site)

  Joint ranges: Franka's data sheet (q_min, q_max).  Torque limits: 87 N m (joints
  1-4), 12 N m (5-7).  Link masses: the values of Franka's published inertial
  parameters rounded (4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74 kg); centres of mass and
  inertias are estimates here (each link a solid cylinder along its DH segment), not
  Franka's identified values.  Armature 0.1 / 0.05 kg m^2 (reflected rotor inertia,
  estimate).  Joint speed, acceleration and jerk limits: enforced by the bridge's
  joint-space smoothing (sim_panda.py has them, from the data sheet).

  Mount: the "base" body sits at the world origin here; sim_panda.py moves it to its
  mount pose and the "tcp" site to its tool length (docs/drivers.md, "The simulated
  Panda").  Contacts are off.
  Servo: one "general" actuator per joint, force = kp (ctrl - q) - kv qdot, gravity
  compensated (gravcomp); a driver adds velocity and inverse-dynamics feed-forward
  through ctrl (mjarm.py).
-->
<mujoco model="sim_panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast">
    <flag contact="disable"/>
  </option>

  <default>
    <joint type="hinge" axis="0 0 1" armature="0.1"/>
    <geom type="capsule" contype="0" conaffinity="0" density="0" rgba="0.92 0.92 0.92 1"/>
    <site size="0.006" rgba="1 0.3 0.1 1"/>
    <default class="big">
      <general biastype="affine" gainprm="4000" biasprm="0 -4000 -200" forcerange="-87 87"/>
    </default>
    <default class="wrist">
      <joint armature="0.05"/>
      <general biastype="affine" gainprm="1000" biasprm="0 -1000 -40" forcerange="-12 12"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0.418 2" dir="0 0 -1"/>
    <geom name="table" type="box" pos="0 0.418 -0.02" size="0.825 0.418 0.02" rgba="0.55 0.45 0.35 1"/>

    <body name="base" pos="0 0 0">
      <geom type="cylinder" size="0.07 0.03" pos="0 0 0.03" rgba="0.25 0.25 0.28 1"/>

      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <joint name="joint1" class="big" range="-2.8973 2.8973"/>
        <inertial pos="0 0 -0.15" mass="4.97" diaginertia="0.05 0.05 0.01"/>
        <geom size="0.06" fromto="0 0 -0.28 0 0 0"/>

        <body name="link2" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
          <joint name="joint2" class="big" range="-1.7628 1.7628"/>
          <inertial pos="0 -0.03 0" mass="0.65" diaginertia="0.003 0.003 0.002"/>
          <geom size="0.06" fromto="0 0 -0.06 0 0 0.06"/>

          <body name="link3" pos="0 -0.316 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
            <joint name="joint3" class="big" range="-2.8973 2.8973"/>
            <inertial pos="0.04 0 -0.12" mass="3.23" diaginertia="0.03 0.03 0.008"/>
            <geom size="0.055" fromto="0 0 -0.316 0 0 -0.05"/>
            <geom size="0.05" fromto="0 0 0 0.0825 0 0"/>

            <body name="link4" pos="0.0825 0 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
              <joint name="joint4" class="big" range="-3.0718 -0.0698"/>
              <inertial pos="-0.04 0.12 0" mass="3.59" diaginertia="0.03 0.008 0.03"/>
              <geom size="0.055" fromto="0 0 -0.05 0 0 0.05"/>
              <geom size="0.05" fromto="0 0 0 -0.0825 0.1 0"/>

              <body name="link5" pos="-0.0825 0.384 0" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
                <joint name="joint5" class="wrist" range="-2.8973 2.8973"/>
                <inertial pos="0 0 -0.15" mass="1.23" diaginertia="0.02 0.02 0.003"/>
                <geom size="0.05" fromto="0 0 -0.28 0 0 0"/>

                <body name="link6" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                  <joint name="joint6" class="wrist" range="-0.0175 3.7525"/>
                  <inertial pos="0.04 0 0" mass="1.67" diaginertia="0.004 0.006 0.006"/>
                  <geom size="0.05" fromto="0 0 -0.04 0 0 0.04"/>
                  <geom size="0.045" fromto="0 0 0 0.088 0 0"/>

                  <body name="link7" pos="0.088 0 0" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                    <joint name="joint7" class="wrist" range="-2.8973 2.8973"/>
                    <inertial pos="0 0 0.08" mass="0.74" diaginertia="0.001 0.001 0.001"/>
                    <geom size="0.04" fromto="0 0 -0.02 0 0 0.107"/>
                    <site name="flange" pos="0 0 0.107"/>
                    <geom name="tool" size="0.012" fromto="0 0 0.107 0 0 0.207" rgba="0.2 0.5 0.9 1"/>
                    <site name="tcp" pos="0 0 0.207"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="joint1" joint="joint1" class="big"/>
    <general name="joint2" joint="joint2" class="big"/>
    <general name="joint3" joint="joint3" class="big"/>
    <general name="joint4" joint="joint4" class="big"/>
    <general name="joint5" joint="joint5" class="wrist"/>
    <general name="joint6" joint="joint6" class="wrist"/>
    <general name="joint7" joint="joint7" class="wrist"/>
  </actuator>
</mujoco>
