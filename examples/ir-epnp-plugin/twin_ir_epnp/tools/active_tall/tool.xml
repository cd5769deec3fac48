<!-- active-tall: the shipped active tool with its third LED on a post 20 mm
     taller (marker2 at z = 0.055 m), so the four LEDs stand further from one
     plane and EPnP is better conditioned.  `../common.xml` is the shipped
     tools' shared body and materials: the twin supplies it.  The body `frame`
     is the tool frame T (the triplet ref_a/b/c on the back of the plate). -->
<mujoco model="active-tall tool">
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
        <geom name="led_post0" class="led_post" pos="0.004 0.013 0.0155" size="0.003 0.0045"/>
        <geom name="led_post1" class="led_post" pos="0.092 0.006 0.0155" size="0.003 0.0045"/>
        <geom name="led_post2" class="led_post" pos="0.073 0.034 0.0305" size="0.003 0.0195"/>
        <geom name="led_post3" class="led_post" pos="0.036 0.064 0.0155" size="0.003 0.0045"/>
        <geom name="marker0" class="led" pos="0.004 0.013 0.025"/>
        <geom name="marker1" class="led" pos="0.092 0.006 0.025"/>
        <geom name="marker2" class="led" pos="0.073 0.034 0.055"/>
        <geom name="marker3" class="led" pos="0.036 0.064 0.025"/>
      </body>
    </body>
  </worldbody>
</mujoco>
