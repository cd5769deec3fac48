<!-- Intel RealSense D435i, body frame = the ir1 (left imager, depth) optical
     frame: x right, y down, z forward.  The cameras carry no intrinsics here:
     twin.rig sets resolution, focalpixel, principalpixel and each lens pose
     from camera.toml, the one camera specification file.  Each MuJoCo camera
     is rotated by pi about x because a MuJoCo camera looks down its -z with
     +y up.  Dimensions in the README beside this file. -->
<mujoco model="d435i">
  <default>
    <default class="d435i">
      <geom contype="0" conaffinity="0" group="1" density="1000"/>
    </default>
  </default>

  <asset>
    <material name="d435i_housing" rgba="0.12 0.12 0.13 1" specular="0.3"/>
    <material name="d435i_glass" rgba="0.02 0.02 0.03 1" specular="0.8" shininess="0.9"/>
  </asset>

  <worldbody>
    <body name="module" childclass="d435i">
      <!-- 90 x 25 x 25 mm housing; the lenses sit 4.2 mm behind the glass. -->
      <geom name="housing" type="box" pos="0.0175 0 -0.0083" size="0.045 0.0125 0.0125" material="d435i_housing"/>
      <geom name="glass" type="box" pos="0.0175 0 0.0041" size="0.043 0.0105 0.0002" material="d435i_glass"/>
      <camera name="color" quat="0 1 0 0"/>
      <camera name="ir1" quat="0 1 0 0"/>
      <camera name="ir2" quat="0 1 0 0"/>
      <camera name="depth" quat="0 1 0 0"/>
      <site name="projector" size="0.002" rgba="1 0 0 0" group="5"/>
    </body>
  </worldbody>
</mujoco>
