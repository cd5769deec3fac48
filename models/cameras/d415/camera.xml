<!-- Intel RealSense D415, body frame = the ir1 (left imager, depth) optical frame: x right,
     y down, z forward.  The cameras carry no intrinsics here: twin.rig sets
     resolution, focalpixel, principalpixel and each lens pose from camera.toml,
     the one camera specification file.  Each MuJoCo camera is rotated by pi
     about x because a MuJoCo camera looks down its -z with +y up.  Dimensions
     in the README beside this file. -->
<mujoco model="d415">
  <default>
    <default class="d415">
      <geom contype="0" conaffinity="0" group="1" density="1000"/>
    </default>
  </default>

  <asset>
    <material name="d415_housing" rgba="0.12 0.12 0.13 1" specular="0.3"/>
    <material name="d415_glass" rgba="0.02 0.02 0.03 1" specular="0.8" shininess="0.9"/>
  </asset>

  <worldbody>
    <body name="module" childclass="d415">
      <!-- 99 x 23 x 20 mm housing; the lenses sit 4.2 mm behind the glass. -->
      <geom name="housing" type="box" pos="0.020 0 -0.0058" size="0.0495 0.0115 0.010" material="d415_housing"/>
      <geom name="glass" type="box" pos="0.020 0 0.0041" size="0.0475 0.0095 0.0002" material="d415_glass"/>
      <camera name="color" quat="0 1 0 0"/>
      <camera name="ir1" quat="0 1 0 0"/>
      <camera name="ir2" quat="0 1 0 0"/>
      <camera name="depth" quat="0 1 0 0"/>
      <site name="projector" size="0.002" rgba="1 0 0 0" group="5"/>
    </body>
  </worldbody>
</mujoco>
