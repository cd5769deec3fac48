<!-- Passive tool (paper's method 2): a pointer whose plate carries four 16 mm
     spheres painted fluorescent yellow.  The body `frame` (tool/frame once attached) is the tool frame T,
     defined by the triplet ref_a/b/c on the back of the plate.  Layout in
     models/tools/README.md. -->
<mujoco model="passive tool">
  <include file="../common.xml"/>
  <worldbody>
    <body name="tool_mount">
      <body name="frame" childclass="tool" pos="-0.05 -0.03 -0.005" gravcomp="1">
        <geom name="plate" class="tool_plate"/>
        <geom name="shaft" class="tool_shaft"/>
        <geom name="tip_cone" class="tool_tip"/>
        <site name="tooltip" class="tooltip"/>
        <geom name="ref_a" class="tool_reference_sphere" pos="0 0 0"/>
        <geom name="ref_b" class="tool_reference_sphere" pos="0.1 0 0"/>
        <geom name="ref_c" class="tool_reference_sphere" pos="0.03 0.06 0"/>
        <geom name="sphere_post0" class="sphere_post" pos="0.004 0.013 0.0135" size="0.0025 0.0025"/>
        <geom name="sphere_post1" class="sphere_post" pos="0.092 0.006 0.0135" size="0.0025 0.0025"/>
        <geom name="sphere_post2" class="sphere_post" pos="0.073 0.034 0.0185" size="0.0025 0.0075"/>
        <geom name="sphere_post3" class="sphere_post" pos="0.036 0.064 0.0135" size="0.0025 0.0025"/>
        <geom name="marker0" class="passive_sphere" pos="0.004 0.013 0.025"/>
        <geom name="marker1" class="passive_sphere" pos="0.092 0.006 0.025"/>
        <geom name="marker2" class="passive_sphere" pos="0.073 0.034 0.035"/>
        <geom name="marker3" class="passive_sphere" pos="0.036 0.064 0.025"/>
      </body>
    </body>
  </worldbody>
</mujoco>
