<!--
  Float robot for paddy fields (Kameyama & Iizuka, "Collision Detection of Small Paddy-Field
  Robots with Soft Obstacles ...", sec. 2.1): 240 (Y, lateral) x 365 (X, along travel) x 340 (Z) mm,
  3.45 kg, two star wheels of 180 mm diameter, 25 mm thick, 8 lobes, track width 140 mm, balance
  floats at the front and rear, 20 mm clearance between the robot's bottom and the bed at 50 mm water.

  Frames (REP-103): X forward, Y left, Z up. The base_link origin is the midpoint of the wheel
  axle. Nominal values only: paddysim's RobotParams (src/paddysim/physics/params.py) is the source of truth
  and overrides masses, motor, friction and float geometry when a scene is built; this file
  compiles on its own for the MuJoCo viewer (with MuJoCo's default motor gains). Geometry of parts the paper does not give (float,
  deck and hull sizes, mass split) is a design estimate, documented in docs/model.md.
-->
<mujoco model="paddy_float_robot">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="robot">
      <!-- friction: set from RobotParams (wheel_friction, float_friction) by paddysim -->
      <geom contype="3" conaffinity="0" condim="3"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" mass="0"/>
      </default>
      <default class="displacement">
        <!-- water-displacing volume for paddysim's buoyancy (no collision, no mass) -->
        <geom type="box" contype="0" conaffinity="0" group="4" density="0" mass="0" rgba="0 0.5 1 0.3"/>
      </default>
      <default class="float">
        <!-- closed-cell foam float: mass set explicitly, volume gives buoyancy in paddysim.
             priority 1: float contacts use the float's own friction (RobotParams.float_friction)
             instead of MuJoCo's max of the two geoms' (the bed's 0.9 is the lobes' value). -->
        <geom type="box" rgba="0.95 0.55 0.1 1" group="3" priority="1"/>
      </default>
      <default class="wheel_lobe">
        <!-- star-wheel protrusion; 8 per wheel (paper sec. 2.1) -->
        <geom type="capsule" size="0.008" rgba="0.2 0.2 0.2 1" group="3" mass="0.035"/>
      </default>
      <default class="wheel_joint">
        <!-- armature (reflected gearbox inertia), damping and frictionloss (gearbox losses):
             set from paddysim's MotorParams when a scene is built -->
        <joint type="hinge" axis="0 1 0"/>
      </default>
    </default>
  </default>

  <asset>
    <!-- float bows: the lower-front quadrant of a 50 mm radius (centre 70 mm above the bed, tangent
         to the float bottom 20 mm above the bed) up to the float nose, then a vertical face to
         the float top (90 mm); extruded across the 240 mm float width.  See docs/calibration.md. -->
    <mesh name="float_front_bow_mesh" vertex="0.18250 -0.12 -0.01500  0.18207 -0.12 -0.02153  0.18080 -0.12 -0.02794  0.17869 -0.12 -0.03413  0.17580 -0.12 -0.04000  0.17217 -0.12 -0.04544  0.16786 -0.12 -0.05036  0.16294 -0.12 -0.05467  0.15750 -0.12 -0.05830  0.15163 -0.12 -0.06119  0.14544 -0.12 -0.06330  0.13903 -0.12 -0.06457  0.13250 -0.12 -0.06500  0.18250 -0.12 0.00500  0.13250 -0.12 0.00500  0.18250 0.12 -0.01500  0.18207 0.12 -0.02153  0.18080 0.12 -0.02794  0.17869 0.12 -0.03413  0.17580 0.12 -0.04000  0.17217 0.12 -0.04544  0.16786 0.12 -0.05036  0.16294 0.12 -0.05467  0.15750 0.12 -0.05830  0.15163 0.12 -0.06119  0.14544 0.12 -0.06330  0.13903 0.12 -0.06457  0.13250 0.12 -0.06500  0.18250 0.12 0.00500  0.13250 0.12 0.00500"/>
    <mesh name="float_rear_bow_mesh" vertex="-0.09750 -0.12 -0.01500  -0.09793 -0.12 -0.02153  -0.09920 -0.12 -0.02794  -0.10131 -0.12 -0.03413  -0.10420 -0.12 -0.04000  -0.10783 -0.12 -0.04544  -0.11214 -0.12 -0.05036  -0.11706 -0.12 -0.05467  -0.12250 -0.12 -0.05830  -0.12837 -0.12 -0.06119  -0.13456 -0.12 -0.06330  -0.14097 -0.12 -0.06457  -0.14750 -0.12 -0.06500  -0.09750 -0.12 0.00500  -0.14750 -0.12 0.00500  -0.09750 0.12 -0.01500  -0.09793 0.12 -0.02153  -0.09920 0.12 -0.02794  -0.10131 0.12 -0.03413  -0.10420 0.12 -0.04000  -0.10783 0.12 -0.04544  -0.11214 0.12 -0.05036  -0.11706 0.12 -0.05467  -0.12250 0.12 -0.05830  -0.12837 0.12 -0.06119  -0.13456 0.12 -0.06330  -0.14097 0.12 -0.06457  -0.14750 0.12 -0.06500  -0.09750 0.12 0.00500  -0.14750 0.12 0.00500"/>
  </asset>

  <worldbody>
    <!-- the start pose: qpos0 (keyframe "start"), moved to RobotParams.start_x by paddysim -->
    <body name="base_link" pos="0 0 0.085" childclass="robot">
      <freejoint name="root"/>
      <!-- motors + gearboxes between the wheels, on the axle (estimate: 2 x 0.5 kg) -->
      <geom name="motor_box" type="box" size="0.04 0.05 0.03" mass="1.0"
            rgba="0.3 0.3 0.35 1"/>
      <!-- deck plate above the wheels joining the floats -->
      <geom name="deck" type="box" size="0.1825 0.12 0.005" pos="0 0 0.1"
            mass="0.6" rgba="0.8 0.8 0.8 1"/>
      <!-- electronics and battery box; top at 340 mm above the bed (paper: height 340 mm) -->
      <geom name="hull" type="box" size="0.06 0.05 0.075" pos="0 0 0.18"
            mass="0.95" rgba="0.2 0.4 0.7 1"/>
      <!-- floats: pontoons 85 (X) x 240 (Y) x 70 (Z) mm, bottom 20 mm above the bed (paper sec. 2.1
           clearance).  Forward end (bow, facing the direction of travel on both floats): the
           quarter round of radius 50 mm in `float_*_bow_mesh`; aft end: a half cylinder of radius
           35 mm (stern); a thin full-height core joins them.  Collision uses these; buoyancy uses
           the `displacement` box of equal volume (cross-section: 50 x 70 - (50^2 - pi 50^2 / 4)
           + pi 35^2 / 2 = 4888 mm^2 = 69.83 x 70 mm): `buoyancy_front` / `buoyancy_rear`. -->
      <geom name="float_front_core" class="float" size="0.0075 0.12 0.035" pos="0.1325 0 -0.03" mass="0.02"/>
      <geom name="float_front_bow" class="float" type="mesh" mesh="float_front_bow_mesh" mass="0.015"/>
      <geom name="float_front_stern" class="float" type="cylinder" size="0.035 0.12" pos="0.1325 0 -0.03"
            euler="1.5707963 0 0" mass="0.015"/>
      <geom name="float_rear_core" class="float" size="0.0075 0.12 0.035" pos="-0.1475 0 -0.03" mass="0.02"/>
      <geom name="float_rear_bow" class="float" type="mesh" mesh="float_rear_bow_mesh" mass="0.015"/>
      <geom name="float_rear_stern" class="float" type="cylinder" size="0.035 0.12" pos="-0.1475 0 -0.03"
            euler="1.5707963 0 0" mass="0.015"/>
      <geom name="buoyancy_front" class="displacement" size="0.034914 0.12 0.035" pos="0.14 0 -0.03"/>
      <geom name="buoyancy_rear" class="displacement" size="0.034914 0.12 0.035" pos="-0.14 0 -0.03"/>
      <!-- struts between floats and deck (visual) -->
      <geom class="visual" type="box" size="0.01 0.11 0.025" pos="0.14 0 0.075" rgba="0.7 0.7 0.7 1"/>
      <geom class="visual" type="box" size="0.01 0.11 0.025" pos="-0.14 0 0.075" rgba="0.7 0.7 0.7 1"/>
      <!-- IMU (WitMotion HWT905) on the deck, axes aligned with base_link (paper Fig. 3) -->
      <site name="imu_site" pos="0 0 0.11" size="0.01" rgba="1 0 0 1"/>

      <body name="wheel_left_link" pos="0 0.07 0">
        <joint name="wheel_left_joint" class="wheel_joint"/>
        <geom name="wheel_left_hub" type="cylinder" size="0.03 0.0125"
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
        <geom name="wheel_right_hub" type="cylinder" size="0.03 0.0125"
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
    <!-- DC gear motor at constant voltage = velocity servo: torque = kv (w_ctrl - w), |torque| <= stall,
         kv = stall torque / no-load speed, ctrl = no-load speed x u_m (rad/s).  kv, forcerange and
         ctrlrange come from paddysim's MotorParams (src/paddysim/physics/params.py, the one source of these
         numbers) when a scene is built; on its own this file has MuJoCo's kv = 1 and no limits. -->
    <velocity name="wheel_left_motor" joint="wheel_left_joint"/>
    <velocity name="wheel_right_motor" joint="wheel_right_joint"/>
  </actuator>

  <keyframe>
    <!-- the start pose = qpos0 (base_link's pos above, level, wheels at 0); Simulator.reset
         loads it, then applies the seed's randomisation -->
    <key name="start"/>
  </keyframe>

  <sensor>
    <accelerometer name="imu_accel" site="imu_site"/>
    <gyro name="imu_gyro" site="imu_site"/>
    <framequat name="imu_quat" objtype="site" objname="imu_site"/>
    <!-- the wheels' true state for paddysim's encoder and current-sensor models
         (src/paddysim/physics/wheel_sensors.py): joint angle (rad), joint speed (rad/s) and the
         actuator's torque at the wheel (N m); read only, nothing feeds back -->
    <jointpos name="wheel_left_angle" joint="wheel_left_joint"/>
    <jointpos name="wheel_right_angle" joint="wheel_right_joint"/>
    <jointvel name="wheel_left_speed" joint="wheel_left_joint"/>
    <jointvel name="wheel_right_speed" joint="wheel_right_joint"/>
    <actuatorfrc name="wheel_left_torque" actuator="wheel_left_motor"/>
    <actuatorfrc name="wheel_right_torque" actuator="wheel_right_motor"/>
  </sensor>
</mujoco>
