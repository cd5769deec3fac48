<!-- Shared defaults and materials of the three tools (one printed pointer
     body, three marker kinds).  Included by each tool.xml. -->
<mujoco>
  <default>
    <default class="tool">
      <geom contype="0" conaffinity="0" group="1" density="1250" material="tool_printed"/>
      <!-- 120 x 80 x 6 mm plate in front of the triplet. -->
      <default class="tool_plate">
        <geom type="box" pos="0.05 0.03 0.008" size="0.06 0.04 0.003"/>
      </default>
      <default class="tool_shaft">
        <geom type="cylinder" fromto="0.05 -0.01 0.008 0.05 -0.118 0.008" size="0.003" material="tool_steel"/>
      </default>
      <default class="tool_tip">
        <geom type="capsule" fromto="0.05 -0.118 0.008 0.05 -0.1285 0.008" size="0.0015" material="tool_steel"/>
      </default>
      <default class="tooltip">
        <site type="sphere" pos="0.05 -0.13 0.008" size="0.001" rgba="1 0 0 0" group="5"/>
      </default>
      <default class="tool_reference_sphere">
        <geom type="sphere" size="0.005" material="tool_reference_white"/>
      </default>
      <default class="led_post">
        <geom type="cylinder" material="tool_printed"/>
      </default>
      <!-- 850 nm LED in a 10 mm diffuser: emissive on the IR streams only
           (twin.rig swaps the material per stream). -->
      <default class="led">
        <geom type="sphere" size="0.005" material="led_diffuser"/>
      </default>
      <default class="sphere_post">
        <geom type="cylinder" material="tool_printed"/>
      </default>
      <default class="passive_sphere">
        <geom type="sphere" size="0.008" material="fluorescent_yellow"/>
      </default>
    </default>
  </default>
  <asset>
    <material name="tool_printed" rgba="0.25 0.27 0.30 1" specular="0.1"/>
    <material name="tool_steel" rgba="0.62 0.63 0.66 1" specular="0.6" shininess="0.7"/>
    <material name="tool_reference_white" rgba="0.92 0.92 0.90 1" specular="0" shininess="0"/>
    <material name="led_diffuser" rgba="0.85 0.85 0.88 1" specular="0.2"/>
    <material name="fluorescent_yellow" rgba="0.93 1.0 0.08 1" specular="0.1" shininess="0.2"/>
  </asset>
</mujoco>
