<!--
  Water tank of the paper's experiment (sec. 2.1): acrylic tank, 50 mm glass-bead bed (the bed
  surface is z = 0), 50 mm of water above it.  The bed is a soft contact plane; the water is a
  visual plane only: buoyancy and drag are computed by paddysim (MuJoCo's fluid model has no
  free surface).  The ridge is built procedurally into the empty body `ridge_link`
  (src/paddysim/physics/ridge.py).  Tank walls, lengths and contact softness are overridden from
  paddysim's SceneParams when a scene is built.
-->
<mujoco model="paddy_tank">
  <include file="robot.xml"/>

  <!-- gravity 9.81 m/s^2: the tank's, rounded (local gravity in Japan is about 9.80).  The
       detector's g, 9.80665 (detector.trace.STANDARD_GRAVITY), is the conventional value
       that defines the sensor's unit "g"; the two differ by 0.34 mg, a third of the
       simulated accelerometer's 1 mg turn-on bias (docs/model.md, "IMU") -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81" cone="elliptic"
          impratio="1"/>

  <default>
    <default class="tank">
      <geom contype="0" conaffinity="1" condim="3" rgba="0.75 0.85 0.9 0.25"/>
    </default>
    <default class="ridge_cell">
      <!-- collides with the robot only (bit 2); no cell-cell or cell-bed contacts -->
      <geom type="box" contype="0" conaffinity="2" condim="3" rgba="0.78 0.72 0.55 1"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.55 0.5 0.4" rgb2="0.5 0.45 0.36"
             width="256" height="256"/>
    <material name="beads" texture="grid" texrepeat="20 20" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="top" pos="1 0 2" dir="0 0 -1" directional="true"/>
    <!-- bed surface: soft contact so the star wheels sink a little (solref/solimp from BedParams) -->
    <geom name="bed" class="tank" type="plane" pos="1 0 0" size="1 0.3 0.01" material="beads"
          rgba="1 1 1 1"/>
    <geom name="wall_start" class="tank" type="box" pos="-0.005 0 0.075" size="0.005 0.3 0.075"/>
    <geom name="wall_end" class="tank" type="box" pos="2.005 0 0.075" size="0.005 0.3 0.075"/>
    <geom name="wall_left" class="tank" type="box" pos="1 0.305 0.075" size="1 0.005 0.075"/>
    <geom name="wall_right" class="tank" type="box" pos="1 -0.305 0.075" size="1 0.005 0.075"/>
    <geom name="water_surface" type="box" pos="1 0 0.05" size="1 0.3 0.0001" contype="0"
          conaffinity="0" group="1" rgba="0.2 0.45 0.85 0.25"/>
    <body name="ridge_link" pos="0.9 0 0"/>
  </worldbody>

  <sensor>
    <!-- ground truth, computed inside MuJoCo (no Python loop over contacts) -->
    <contact name="ridge_net" subtree1="base_link" subtree2="ridge_link" data="found force torque"
             reduce="netforce"/>
    <contact name="ridge_slots" subtree1="base_link" subtree2="ridge_link" data="found force"
             reduce="maxforce" num="24"/>
    <contact name="bed_net" subtree1="base_link" geom2="bed" data="found force" reduce="netforce"/>
    <contact name="wheel_left_load" subtree1="wheel_left_link" data="found force" reduce="netforce"/>
    <contact name="wheel_right_load" subtree1="wheel_right_link" data="found force" reduce="netforce"/>
    <framelinvel name="imu_linvel" objtype="site" objname="imu_site"/>
    <framepos name="base_pos" objtype="xbody" objname="base_link"/>
    <framequat name="base_quat" objtype="xbody" objname="base_link"/>
    <framelinvel name="base_linvel" objtype="xbody" objname="base_link"/>
    <frameangvel name="base_angvel" objtype="xbody" objname="base_link" reftype="xbody" refname="base_link"/>
  </sensor>
</mujoco>
