<!--
  Float robot for paddy fields (Kameyama & Iizuka, "Collision Detection of Small Paddy-Field
  Robots with Soft Obstacles ...", sec. 2.1): 240 (Y, lateral) x 365 (X, along travel) x 340 (Z) mm,
  3.45 kg, two star wheels of 180 mm diameter, 25 mm thick, 8 lobes, track width 140 mm, balance
  floats at the front and rear, 20 mm clearance between the robot's bottom and the bed at 50 mm water.

  Frames (REP-103): X forward, Y left, Z up. The base_link origin is the midpoint of the wheel
  axle. Nominal values only: paddysim's RobotParams (src/paddysim/params.py) is the source of truth
  and overrides masses, motor, friction and float geometry when a scene is built; this file
  compiles on its own for the MuJoCo viewer. Geometry of parts the paper does not give (float,
  deck and hull sizes, mass split) is a design estimate, documented in docs/model.md.
-->
<mujoco model="paddy_float_robot">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="robot">
      <geom contype="3" conaffinity="0" condim="3" friction="0.6 0.005 0.0001"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" mass="0"/>
      </default>
      <default class="displacement">
        <!-- water-displacing volume for paddysim's buoyancy (no collision, no mass) -->
        <geom type="box" contype="0" conaffinity="0" group="4" density="0" mass="0" rgba="0 0.5 1 0.3"/>
      </default>
      <default class="float">
        <!-- closed-cell foam float: mass set explicitly, volume gives buoyancy in paddysim -->
        <geom type="box" rgba="0.95 0.55 0.1 1" group="3"/>
      </default>
      <default class="wheel_lobe">
        <!-- star-wheel protrusion; 8 per wheel (paper sec. 2.1) -->
        <geom type="capsule" size="0.008" rgba="0.2 0.2 0.2 1" group="3" mass="0.035"/>
      </default>
      <default class="wheel_joint">
        <!-- armature: reflected gearbox inertia (estimate); damping: gearbox losses (estimate) -->
        <joint type="hinge" axis="0 1 0" armature="0.005" damping="0.02"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base_link" pos="0 0 0.085">
      <freejoint name="root"/>
      <!-- motors + gearboxes between the wheels, on the axle (estimate: 2 x 0.5 kg) -->
      <geom name="motor_box" class="robot" type="box" size="0.04 0.05 0.03" mass="1.0"
            rgba="0.3 0.3 0.35 1"/>
      <!-- deck plate above the wheels joining the floats -->
      <geom name="deck" class="robot" type="box" size="0.1825 0.12 0.005" pos="0 0 0.1"
            mass="0.6" rgba="0.8 0.8 0.8 1"/>
      <!-- electronics and battery box; top at 340 mm above the bed (paper: height 340 mm) -->
      <geom name="hull" class="robot" type="box" size="0.06 0.05 0.075" pos="0 0 0.18"
            mass="0.95" rgba="0.2 0.4 0.7 1"/>
      <!-- floats: pontoons 85 (X) x 240 (Y) x 70 (Z) mm with round ends (radius 35 mm), bottom
           20 mm above the bed (paper sec. 2.1 clearance): a 15 mm box core and two half
           cylinders.  Collision uses these; buoyancy uses the `displacement` box of equal
           volume (stadium cross-section 15 x 70 + pi 35^2 = 4898 mm^2 = 69.97 x 70 mm). -->
      <geom name="float_front_core" class="float" size="0.0075 0.12 0.035" pos="0.14 0 -0.03" mass="0.02"/>
      <geom name="float_front_bow" class="float" type="cylinder" size="0.035 0.12" pos="0.1475 0 -0.03"
            euler="1.5707963 0 0" mass="0.015"/>
      <geom name="float_front_stern" class="float" type="cylinder" size="0.035 0.12" pos="0.1325 0 -0.03"
            euler="1.5707963 0 0" mass="0.015"/>
      <geom name="float_rear_core" class="float" size="0.0075 0.12 0.035" pos="-0.14 0 -0.03" mass="0.02"/>
      <geom name="float_rear_bow" class="float" type="cylinder" size="0.035 0.12" pos="-0.1325 0 -0.03"
            euler="1.5707963 0 0" mass="0.015"/>
      <geom name="float_rear_stern" class="float" type="cylinder" size="0.035 0.12" pos="-0.1475 0 -0.03"
            euler="1.5707963 0 0" mass="0.015"/>
      <geom name="float_front" class="displacement" size="0.034985 0.12 0.035" pos="0.14 0 -0.03"/>
      <geom name="float_rear" class="displacement" size="0.034985 0.12 0.035" pos="-0.14 0 -0.03"/>
      <!-- struts between floats and deck (visual) -->
      <geom class="visual" type="box" size="0.01 0.11 0.025" pos="0.14 0 0.075" rgba="0.7 0.7 0.7 1"/>
      <geom class="visual" type="box" size="0.01 0.11 0.025" pos="-0.14 0 0.075" rgba="0.7 0.7 0.7 1"/>
      <!-- IMU (WitMotion HWT905) on the deck, axes aligned with base_link (paper Fig. 3) -->
      <site name="imu_site" pos="0 0 0.11" size="0.01" rgba="1 0 0 1"/>

      <body name="wheel_left_link" pos="0 0.07 0">
        <joint name="wheel_left_joint" class="wheel_joint"/>
        <geom name="wheel_left_hub" class="robot" type="cylinder" size="0.03 0.0125"
              euler="1.5707963 0 0" mass="0.12" rgba="0.4 0.4 0.4 1"/>
        <geom name="wheel_left_lobe_0" class="wheel_lobe" fromto="0 0 0 0.082 0 0"/>
        <geom name="wheel_left_lobe_1" class="wheel_lobe" fromto="0 0 0 0.05798 0 0.05798"/>
        <geom name="wheel_left_lobe_2" class="wheel_lobe" fromto="0 0 0 0 0 0.082"/>
        <geom name="wheel_left_lobe_3" class="wheel_lobe" fromto="0 0 0 -0.05798 0 0.05798"/>
        <geom name="wheel_left_lobe_4" class="wheel_lobe" fromto="0 0 0 -0.082 0 0"/>
        <geom name="wheel_left_lobe_5" class="wheel_lobe" fromto="0 0 0 -0.05798 0 -0.05798"/>
        <geom name="wheel_left_lobe_6" class="wheel_lobe" fromto="0 0 0 0 0 -0.082"/>
        <geom name="wheel_left_lobe_7" class="wheel_lobe" fromto="0 0 0 0.05798 0 -0.05798"/>
      </body>
      <body name="wheel_right_link" pos="0 -0.07 0">
        <joint name="wheel_right_joint" class="wheel_joint"/>
        <geom name="wheel_right_hub" class="robot" type="cylinder" size="0.03 0.0125"
              euler="1.5707963 0 0" mass="0.12" rgba="0.4 0.4 0.4 1"/>
        <geom name="wheel_right_lobe_0" class="wheel_lobe" fromto="0 0 0 0.082 0 0"/>
        <geom name="wheel_right_lobe_1" class="wheel_lobe" fromto="0 0 0 0.05798 0 0.05798"/>
        <geom name="wheel_right_lobe_2" class="wheel_lobe" fromto="0 0 0 0 0 0.082"/>
        <geom name="wheel_right_lobe_3" class="wheel_lobe" fromto="0 0 0 -0.05798 0 0.05798"/>
        <geom name="wheel_right_lobe_4" class="wheel_lobe" fromto="0 0 0 -0.082 0 0"/>
        <geom name="wheel_right_lobe_5" class="wheel_lobe" fromto="0 0 0 -0.05798 0 -0.05798"/>
        <geom name="wheel_right_lobe_6" class="wheel_lobe" fromto="0 0 0 0 0 -0.082"/>
        <geom name="wheel_right_lobe_7" class="wheel_lobe" fromto="0 0 0 0.05798 0 -0.05798"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- DC gear motor at constant voltage = velocity servo: torque = kv (w_ctrl - w), |torque| <= stall.
         kv = stall torque / no-load speed; ctrl = no-load speed x u_m (rad/s). Estimates, see docs/model.md. -->
    <velocity name="wheel_left_motor" joint="wheel_left_joint" kv="1.2" forcerange="-1.5 1.5" ctrlrange="-2 2"/>
    <velocity name="wheel_right_motor" joint="wheel_right_joint" kv="1.2" forcerange="-1.5 1.5" ctrlrange="-2 2"/>
  </actuator>

  <sensor>
    <accelerometer name="imu_accel" site="imu_site"/>
    <gyro name="imu_gyro" site="imu_site"/>
    <framequat name="imu_quat" objtype="site" objname="imu_site"/>
  </sensor>
</mujoco>
