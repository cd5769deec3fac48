<!-- The cube target: an ArUco marker on each face but the shaft's (models/tools/README.md).
     Written by `python -m twin.sim.fiducial_targets`; the body `frame` is the
     tool frame T, defined by the triplet ref_a/b/c as on the flat tools. -->
<mujoco model="cube tool">
  <include file="../common.xml"/>

  <asset>
    <texture name="cube_front" type="2d" file="face_front.png"/>
    <material name="cube_front" texture="cube_front" specular="0" shininess="0" reflectance="0"/>
    <texture name="cube_right" type="2d" file="face_right.png"/>
    <material name="cube_right" texture="cube_right" specular="0" shininess="0" reflectance="0"/>
    <texture name="cube_back" type="2d" file="face_back.png"/>
    <material name="cube_back" texture="cube_back" specular="0" shininess="0" reflectance="0"/>
    <texture name="cube_left" type="2d" file="face_left.png"/>
    <material name="cube_left" texture="cube_left" specular="0" shininess="0" reflectance="0"/>
    <texture name="cube_top" type="2d" file="face_top.png"/>
    <material name="cube_top" texture="cube_top" specular="0" shininess="0" reflectance="0"/>
  </asset>
  <worldbody>
    <body name="tool_mount">
      <body name="frame" childclass="tool" pos="-0.05 -0.03 -0.005" gravcomp="1">
        <geom name="core" type="box" pos="0.05 0.03 0.025" size="0.019 0.019 0.019"/>
        <geom name="face_front" type="box" pos="0.05 0.03 0.0445" quat="1 0 0 0" size="0.02 0.02 0.0005" material="cube_front"/>
        <geom name="face_right" type="box" pos="0.0695 0.03 0.025" quat="0.707106781 0 0.707106781 0" size="0.02 0.02 0.0005" material="cube_right"/>
        <geom name="face_back" type="box" pos="0.05 0.03 0.0055" quat="0 0 1 0" size="0.02 0.02 0.0005" material="cube_back"/>
        <geom name="face_left" type="box" pos="0.0305 0.03 0.025" quat="0.707106781 -0 -0.707106781 -0" size="0.02 0.02 0.0005" material="cube_left"/>
        <geom name="face_top" type="box" pos="0.05 0.0495 0.025" quat="0.707106781 -0.707106781 -0 -0" size="0.02 0.02 0.0005" material="cube_top"/>
        <geom name="shaft" type="cylinder" fromto="0.05 0.01 0.025 0.05 -0.118 0.025"
              size="0.003" material="tool_steel"/>
        <geom name="tip_cone" type="capsule" fromto="0.05 -0.118 0.025 0.05 -0.1285 0.025"
              size="0.0015" material="tool_steel"/>
        <site name="tooltip" class="tooltip" pos="0.05 -0.13 0.025"/>
        <geom name="ref_a" class="tool_reference_sphere" pos="0 0 0"/>
        <geom name="ref_b" class="tool_reference_sphere" pos="0.1 0 0"/>
        <geom name="ref_c" class="tool_reference_sphere" pos="0.03 0.06 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
