<scene version="3.0.0">
  <include filename="inc.xml"/>
  <default name="spp" value="1"/>
  <integrator type="path"><integer name="max_depth" value="3"/></integrator>
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0, 0.5, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
  </sensor>
  <shape type="rectangle"><ref id="red"/></shape>
  <shape type="sphere"><float name="radius" value="0.3"/><point name="center" x="0" y="0" z="0.5"/>
    <bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf></shape>
  <emitter type="point"><point name="position" x="0" y="1" z="2"/><rgb name="intensity" value="3"/></emitter>
</scene>

%%--8<--%%
<scene version="3.0.0">
  <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.8, 0.1, 0.1"/></bsdf>
  <shape type="cube"><transform name="to_world"><scale value="0.2"/><translate x="0.5"/></transform>
    <emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>
</scene>
