<!-- Textured area emitters (Mitsuba 3's `area` with a bitmap `radiance`): a triangle-mesh quad (an OBJ with
     uvs) at the back and an analytic rectangle on the left, both facing the camera, and an analytic sphere on
     the floor, each emitting the 8x8 test pattern (sRGB, bilinear, repeat) looked up at the surface's uv.
     The camera sees them directly (the lookup at ray hits) and the floor is lit by them (next-event
     estimation at sampled points, MIS-weighted against BSDF-sampled hits). Rendered by both renderers:
     scripts/make_xml_references.py (Mitsuba 3) and tests/test_textured_emitters.py (hybridgi). -->
<scene version="3.0.0">
    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 1.4, 4.2" target="0, 0.5, 0" up="0, 1, 0"/>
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

    <texture type="bitmap" id="patches">
        <string name="filename" value="patches.png"/>
    </texture>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
        </bsdf>
    </shape>
    <shape type="obj" id="back">
        <string name="filename" value="quad.obj"/>
        <transform name="to_world">
            <scale x="0.9" y="0.6"/>
            <translate x="0.3" y="0.75" z="-0.8"/>
        </transform>
        <emitter type="area">
            <ref name="radiance" id="patches"/>
        </emitter>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world">
            <scale value="0.45"/>
            <rotate y="1" angle="35"/>
            <translate x="-1.2" y="0.6" z="0.2"/>
        </transform>
        <emitter type="area">
            <ref name="radiance" id="patches"/>
        </emitter>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" value="0.6, 0.6, 0.5"/>
        <float name="radius" value="0.3"/>
        <emitter type="area">
            <ref name="radiance" id="patches"/>
        </emitter>
    </shape>
</scene>
