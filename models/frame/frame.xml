<!-- Aluminium frame of the platform: 2020 extrusions on a table, the world
     triplet W and the camera support C with its triplet.  Dimensions in
     models/frame/README.md.  Structure coordinates: z up, the camera looks
     along +y. -->
<mujoco model="platform frame">
  <default>
    <default class="frame">
      <geom contype="0" conaffinity="0" group="1" density="2700"/>
      <default class="extrusion">
        <geom type="box" material="aluminium"/>
      </default>
      <!-- 10 mm matte spheres scanned to define a reference frame. -->
      <default class="frame_reference_sphere">
        <geom type="sphere" size="0.005" material="reference_white" group="1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="table" rgba="0.30 0.28 0.26 1" specular="0.1" reflectance="0"/>
    <material name="aluminium" rgba="0.72 0.73 0.75 1" specular="0.3" shininess="0.4"/>
    <material name="reference_white" rgba="0.92 0.92 0.90 1" specular="0" shininess="0"/>
    <material name="printed_black" rgba="0.08 0.08 0.09 1" specular="0.1"/>
  </asset>

  <worldbody>
    <geom name="table" class="frame" type="plane" size="1.5 1.5 0.25" pos="0 0.3 0" material="table"/>
    <body name="frame" childclass="frame">
      <geom name="rail_left" class="extrusion" pos="-0.12 0.31 0.01" size="0.01 0.39 0.01"/>
      <geom name="rail_right" class="extrusion" pos="0.12 0.31 0.01" size="0.01 0.39 0.01"/>
      <geom name="cross_front" class="extrusion" pos="0 -0.09 0.01" size="0.13 0.01 0.01"/>
      <geom name="cross_back" class="extrusion" pos="0 0.71 0.01" size="0.13 0.01 0.01"/>
      <geom name="camera_post" class="extrusion" pos="0 -0.09 0.13" size="0.01 0.01 0.11"/>

      <!-- World triplet W on a printed plate bolted to the right rail. -->
      <body name="world_reference" pos="0.15 0.05 0.031">
        <geom name="world_plate" type="box" pos="0.06 0.04 -0.008" size="0.075 0.055 0.003" material="printed_black"/>
        <site name="world_frame" size="0.004" rgba="1 0 0 0" group="5"/>
        <geom name="world_ref_a" class="frame_reference_sphere" pos="0 0 0"/>
        <geom name="world_ref_b" class="frame_reference_sphere" pos="0.12 0 0"/>
        <geom name="world_ref_c" class="frame_reference_sphere" pos="0.04 0.08 0"/>
      </body>

      <!-- Camera support C: a plate on the camera post, its triplet on top,
           the D435i clamped at its front edge. -->
      <body name="camera_support" pos="-0.035 -0.14 0.245">
        <geom name="camera_plate" type="box" pos="0.04 0.06 -0.008" size="0.06 0.07 0.003" material="printed_black"/>
        <geom name="camera_riser" type="box" pos="0.035 0.12 0.004" size="0.02 0.01 0.009" material="printed_black"/>
        <site name="camera_frame" size="0.004" rgba="1 0 0 0" group="5"/>
        <geom name="camera_ref_a" class="frame_reference_sphere" pos="0 0 0"/>
        <geom name="camera_ref_b" class="frame_reference_sphere" pos="0.08 0 0"/>
        <geom name="camera_ref_c" class="frame_reference_sphere" pos="0.02 0.05 0"/>
        <!-- ir1 optical centre at structure (0, 0, 0.27): x right, y down, z along +y. -->
        <site name="camera_mount" pos="0.035 0.14 0.025" quat="0.70710678 -0.70710678 0 0" size="0.003" rgba="0 1 0 0" group="5"/>
      </body>
    </body>
  </worldbody>
</mujoco>
