<!-- The 3-DoF arm of the platform: a stepper-driven prismatic axis along the
     camera's optical axis, then two servo revolute joints (yaw about the
     vertical, pitch about the horizontal axis across the rail).  The tool is
     attached at the site `flange`.  Dimensions in models/arm/README.md. -->
<mujoco model="3-dof arm">
  <default>
    <default class="arm">
      <geom contype="0" conaffinity="0" group="1" density="1200" material="arm_printed"/>
      <joint damping="0" armature="0.01"/>
      <default class="prismatic">
        <joint type="slide" armature="0.5"/>
        <position kp="4000" kv="180"/>
      </default>
      <default class="revolute">
        <joint type="hinge"/>
        <position kp="25" kv="1.2"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="arm_printed" rgba="0.18 0.20 0.24 1" specular="0.2"/>
    <material name="arm_steel" rgba="0.55 0.56 0.58 1" specular="0.5" shininess="0.6"/>
  </asset>

  <worldbody>
    <body name="arm_base" childclass="arm" pos="0 0.28 0.02">
      <geom name="linear_rail" type="box" pos="0 0.21 0.01" size="0.02 0.22 0.01" material="arm_steel"/>
      <geom name="stepper" type="box" pos="0 0.45 0.03" size="0.021 0.021 0.02"/>
      <!-- At slide = 0 the joint axes stand 0.60 m in front of the camera;
           positive slide moves the tool towards the camera. -->
      <body name="carriage" pos="0 0.32 0.03" gravcomp="1">
        <joint name="slide" class="prismatic" axis="0 -1 0" range="0 0.2"/>
        <geom name="carriage_plate" type="box" size="0.04 0.04 0.008"/>
        <geom name="column" type="box" pos="0 0 0.11" size="0.012 0.012 0.105"/>
        <body name="yaw_link" pos="0 0 0.222" gravcomp="1">
          <joint name="yaw" class="revolute" axis="0 0 1" range="-1.0472 1.0472"/>
          <geom name="yaw_servo" type="box" pos="0 0 0.01" size="0.02 0.01 0.019"/>
          <geom name="yaw_fork" type="box" pos="0 0 0.034" size="0.025 0.006 0.006"/>
          <body name="pitch_link" pos="0 0 0.048" gravcomp="1">
            <joint name="pitch" class="revolute" axis="1 0 0" range="-0.7854 0.7854"/>
            <geom name="pitch_servo" type="box" size="0.019 0.01 0.02"/>
            <geom name="holder_arm" type="box" pos="0 -0.04 0" size="0.008 0.04 0.006"/>
            <geom name="holder_clamp" type="box" pos="0 -0.076 0" size="0.02 0.004 0.015"/>
            <!-- Tool mounting face: x right, y up, z towards the camera. -->
            <site name="flange" pos="0 -0.08 0" quat="0.70710678 0.70710678 0 0" size="0.003" rgba="0 1 0 0" group="5"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="slide" class="prismatic" joint="slide" ctrlrange="0 0.2"/>
    <position name="yaw" class="revolute" joint="yaw" ctrlrange="-1.0472 1.0472"/>
    <position name="pitch" class="revolute" joint="pitch" ctrlrange="-0.7854 0.7854"/>
  </actuator>
</mujoco>
