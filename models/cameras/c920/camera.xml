<!-- Logitech C920 HD Pro webcam, body frame = its colour lens's optical frame:
     x right, y down, z forward.  The camera carries no intrinsics here: twin.rig
     sets them and the lens pose from camera.toml.  The MuJoCo camera is rotated
     by pi about x because a MuJoCo camera looks down its -z with +y up.
     Dimensions in the README beside this file. -->
<mujoco model="c920">
  <default>
    <default class="c920">
      <geom contype="0" conaffinity="0" group="1" density="1000"/>
    </default>
  </default>

  <asset>
    <material name="c920_housing" rgba="0.08 0.08 0.09 1" specular="0.3"/>
    <material name="c920_glass" rgba="0.02 0.02 0.03 1" specular="0.8" shininess="0.9"/>
  </asset>

  <worldbody>
    <body name="module" childclass="c920">
      <!-- 94 x 29 x 24 mm housing; the lens sits 3 mm behind its glass. -->
      <geom name="housing" type="box" pos="0 0 -0.009" size="0.047 0.0145 0.012" material="c920_housing"/>
      <geom name="glass" type="cylinder" pos="0 0 0.0031" quat="1 0 0 0" size="0.007 0.0002" material="c920_glass"/>
      <camera name="color" quat="0 1 0 0"/>
    </body>
  </worldbody>
</mujoco>
