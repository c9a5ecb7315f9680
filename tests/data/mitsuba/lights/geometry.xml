<!-- Shared by the light scenes: a y-up diffuse floor (6 x 6) with two boxes, a 64x64 camera
     with a box rfilter, path tracer max_depth 3. Each <light>.xml includes this file and adds
     one emitter. Rendered by both renderers: scripts/make_light_references.py (Mitsuba 3) and
     tests/test_lights_mitsuba.py (hybridgi.load_file). -->
<scene version="3.0.0">
    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 2.6, 4.2" target="0, 0.2, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="64"/>
            <integer name="height" value="64"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="grey">
        <rgb name="reflectance" value="0.5, 0.5, 0.5"/>
    </bsdf>
    <bsdf type="diffuse" id="orange">
        <rgb name="reflectance" value="0.7, 0.35, 0.15"/>
    </bsdf>
    <bsdf type="diffuse" id="teal">
        <rgb name="reflectance" value="0.15, 0.55, 0.5"/>
    </bsdf>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="grey"/>
    </shape>
    <shape type="cube" id="box-a">
        <transform name="to_world">
            <scale value="0.5"/>
            <rotate y="1" angle="30"/>
            <translate x="0.4" y="0.5" z="-0.3"/>
        </transform>
        <ref id="orange"/>
    </shape>
    <shape type="cube" id="box-b">
        <transform name="to_world">
            <scale x="0.3" y="0.6" z="0.3"/>
            <rotate y="1" angle="-20"/>
            <translate x="-0.9" y="0.6" z="0.5"/>
        </transform>
        <ref id="teal"/>
    </shape>
</scene>
