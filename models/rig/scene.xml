<!-- The benchmarking platform of the paper (Fig. 2): aluminium frame, 3-DoF arm,
     camera support.  twin.rig attaches the camera (models/cameras/<name>) at the site
     `camera_mount` and one tool (models/tools/*) at the arm's site `flange`. -->
<mujoco model="tracking benchmark rig">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <!-- Offscreen buffer fits the largest stream (colour 1920x1080).  No
       multisampling and no shadows: 5-7x faster on llvmpipe (docs/camera.md) and
       hard marker edges.  Spheres tessellated 40 x 20: the facets then stay
       within 0.12 mm of a 16 mm sphere.  znear/zfar scale with the extent (1 m). -->
  <visual>
    <global offwidth="1920" offheight="1080"/>
    <quality offsamples="0" shadowsize="0" numslices="40" numstacks="20"/>
    <map znear="0.01" zfar="5"/>
    <headlight ambient="0.2 0.2 0.2" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
  </visual>
  <statistic extent="1" center="0 0.3 0.25"/>

  <include file="../frame/frame.xml"/>
  <include file="../arm/arm.xml"/>

  <!-- Untextured backgrounds: on llvmpipe a full-screen texture costs
       ~8 ms a colour frame. -->
  <asset>
    <material name="wall" rgba="0.62 0.60 0.56 1" specular="0"/>
  </asset>

  <worldbody>
    <!-- The lab wall behind the rig: gives every pixel a depth. -->
    <geom name="wall" type="box" pos="0 1.5 0.75" size="1.5 0.01 0.75" material="wall" contype="0" conaffinity="0" group="1"/>
    <light name="key" pos="0.4 -0.3 1.0" dir="-0.4 0.5 -1" directional="true" diffuse="0.35 0.35 0.35" specular="0.1 0.1 0.1"/>
    <light name="fill" pos="-0.5 -0.2 0.8" dir="0.5 0.4 -0.8" directional="true" diffuse="0.15 0.15 0.15" specular="0 0 0"/>
  </worldbody>
</mujoco>
