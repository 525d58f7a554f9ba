<!--
  sim_arm: a 6-DoF arm with UR5e kinematics, for the motion bridge's simulated driver.

  Written for papac-net (no meshes).  Each link body's frame is the UR5e standard-DH
  frame i-1 turned by joint i about its own z, so every joint is a hinge about local z
  at the body origin and the next body sits at (a_i, 0, d_i) turned by Rx(alpha_i).
  That makes the MJCF read like the DH table:

      i   d_i (m)   a_i (m)   alpha_i
      1   0.1625    0          pi/2
      2   0        -0.425      0
      3   0        -0.3922     0
      4   0.1333    0          pi/2
      5   0.0997    0         -pi/2
      6   0.0996    0          0        (the "flange" site)

  Masses and centres of mass: UR's published UR5e dynamics parameters, moved from DH
  frame i into the body frame (c_body = (a_i, 0, d_i) + Rx(alpha_i) c_DH).  Inertias:
  solid-cylinder estimates of each link (UR does not publish them).  Limits: UR5e
  (shoulder and wrists +-2 pi, elbow +-pi; torques 150 N m big joints, 28 N m wrists).
  Joint speed and acceleration limits are enforced on the joint reference by
  sim_arm.py; MuJoCo has none.

  World frame = table frame: x along the table, y across (0 at side A's edge), z up
  from the table top.  sim_arm.py moves the "base" body to the chosen mount pose and
  the "tcp" site to the chosen tool length.  Contacts are off: the arm never touches
  anything, so nothing here stops it from sweeping through the table (the bridge keeps
  setpoints in z in [0, 0.15]).

  Servo: one "general" actuator per joint, force = kp (ctrl - q) - kv qdot, with
  gravity compensated (gravcomp), like a robot controller's joint loop.  sim_arm.py
  folds a velocity feed-forward into ctrl (ctrl = q_ref + kv/kp qdot_ref).
-->
<mujoco model="sim_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast">
    <flag contact="disable"/>
  </option>

  <default>
    <joint type="hinge" axis="0 0 1" armature="0.1"/>
    <geom type="capsule" contype="0" conaffinity="0" density="0" rgba="0.7 0.72 0.75 1"/>
    <site size="0.006" rgba="1 0.3 0.1 1"/>
    <default class="big">
      <joint range="-6.283185 6.283185"/>
      <general biastype="affine" gainprm="20000" biasprm="0 -20000 -600" forcerange="-150 150"/>
    </default>
    <default class="elbow">
      <joint range="-3.141593 3.141593"/>
      <general biastype="affine" gainprm="10000" biasprm="0 -10000 -250" forcerange="-150 150"/>
    </default>
    <default class="wrist">
      <joint range="-6.283185 6.283185"/>
      <general biastype="affine" gainprm="2000" biasprm="0 -2000 -40" forcerange="-28 28"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0.418 2" dir="0 0 -1"/>
    <geom name="table" type="box" pos="0 0.418 -0.02" size="0.825 0.418 0.02" rgba="0.55 0.45 0.35 1"/>

    <body name="base" pos="-0.1 0.25 0">
      <geom type="cylinder" size="0.075 0.045" pos="0 0 0.045" rgba="0.25 0.25 0.28 1"/>

      <body name="shoulder_link" gravcomp="1">
        <joint name="shoulder_pan" class="big"/>
        <inertial pos="0 -0.00193 0.13689" mass="3.761" diaginertia="0.0103 0.0103 0.0067"/>
        <geom size="0.06" fromto="0 0 0.09 0 0 0.1625"/>

        <body name="upper_arm_link" pos="0 0 0.1625" quat="0.70710678 0.70710678 0 0" gravcomp="1">
          <joint name="shoulder_lift" class="big"/>
          <inertial pos="-0.2125 0 0.11336" mass="8.058" quat="0.70710678 0 0.70710678 0" diaginertia="0.1285 0.1285 0.0145"/>
          <geom size="0.06" fromto="0 0 0 0 0 0.13"/>
          <geom size="0.05" fromto="0 0 0.13 -0.425 0 0.13"/>

          <body name="forearm_link" pos="-0.425 0 0" gravcomp="1">
            <joint name="elbow" class="elbow"/>
            <inertial pos="-0.2422 0 0.0265" mass="2.846" quat="0.70710678 0 0.70710678 0" diaginertia="0.0383 0.0383 0.0036"/>
            <geom size="0.05" fromto="0 0 0.13 0 0 0.02"/>
            <geom size="0.04" fromto="0 0 0.02 -0.3922 0 0.02"/>

            <body name="wrist_1_link" pos="-0.3922 0 0" gravcomp="1">
              <joint name="wrist_1" class="wrist"/>
              <inertial pos="0 -0.01634 0.1315" mass="1.37" diaginertia="0.0026 0.0026 0.0022"/>
              <geom size="0.04" fromto="0 0 0.02 0 0 0.1333"/>

              <body name="wrist_2_link" pos="0 0 0.1333" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                <joint name="wrist_2" class="wrist"/>
                <inertial pos="0 0.01634 0.0979" mass="1.3" diaginertia="0.0026 0.0026 0.0022"/>
                <geom size="0.04" fromto="0 0 0 0 0 0.0997"/>

                <body name="wrist_3_link" pos="0 0 0.0997" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
                  <joint name="wrist_3" class="wrist"/>
                  <inertial pos="0 0 0.098441" mass="0.365" diaginertia="0.0002 0.0002 0.0002"/>
                  <geom size="0.035" fromto="0 0 -0.04 0 0 0.0996"/>
                  <site name="flange" pos="0 0 0.0996"/>
                  <!-- A light rod-shaped tool; its tip is the tool point. -->
                  <geom name="tool" size="0.012" fromto="0 0 0.0996 0 0 0.1996" rgba="0.2 0.5 0.9 1"/>
                  <site name="tcp" pos="0 0 0.1996"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="shoulder_pan" joint="shoulder_pan" class="big"/>
    <general name="shoulder_lift" joint="shoulder_lift" class="big"/>
    <general name="elbow" joint="elbow" class="elbow"/>
    <general name="wrist_1" joint="wrist_1" class="wrist"/>
    <general name="wrist_2" joint="wrist_2" class="wrist"/>
    <general name="wrist_3" joint="wrist_3" class="wrist"/>
  </actuator>
</mujoco>
