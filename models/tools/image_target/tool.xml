<!-- Image-target tool (paper's method 1): a pointer whose plate carries a
     printed planar image target (target.png, 120 x 80 mm) on its front face.
     The body `frame` (tool/frame once attached) is the tool frame T, defined by the triplet
     tool_ref_a/b/c on the back of the plate.  MuJoCo maps the image onto the
     box's +z face with image left -> +x and image top -> +y; the corners in T
     are listed in models/tools/README.md. -->
<mujoco model="image-target tool">
  <include file="../common.xml"/>
  <asset>
    <texture name="image_target" type="2d" file="target.png"/>
    <material name="image_target" texture="image_target" specular="0" shininess="0" reflectance="0"/>
  </asset>
  <worldbody>
    <body name="tool_mount">
      <body name="frame" childclass="tool" pos="-0.05 -0.03 -0.005" gravcomp="1">
        <geom name="plate" class="tool_plate" material="image_target"/>
        <geom name="shaft" class="tool_shaft"/>
        <geom name="tip_cone" class="tool_tip"/>
        <site name="tooltip" class="tooltip"/>
        <geom name="ref_a" class="tool_reference_sphere" pos="0 0 0"/>
        <geom name="ref_b" class="tool_reference_sphere" pos="0.1 0 0"/>
        <geom name="ref_c" class="tool_reference_sphere" pos="0.03 0.06 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
