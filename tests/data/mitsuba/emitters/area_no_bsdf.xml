<!-- An open scene lit by a rectangle area light that has no BSDF: Mitsuba 3 gives such an emitter a
     black diffuse BSDF (reflectance 0), and the default diffuse 0.5 only to shapes without an
     emitter. A light-grey floor and a box under a large light close above them, so that the light
     reflected by the emitter's own surface would be a few percent of the image. Rendered by both
     renderers: scripts/make_xml_references.py (Mitsuba 3) and tests/test_mitsuba_xml.py (hybridgi). -->
<scene version="3.0.0">
    <integrator type="path">
        <integer name="max_depth" value="8"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1.2, 4.0" target="0, 0.6, 0" up="0, 1, 0"/>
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

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
        </bsdf>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world">
            <scale value="0.4"/>
            <rotate y="1" angle="25"/>
            <translate x="-0.3" y="0.4" z="0.2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.5, 0.3"/>
        </bsdf>
    </shape>
    <!-- the light: no <bsdf>, facing down -->
    <shape type="rectangle" id="light">
        <transform name="to_world">
            <scale value="1.2"/>
            <rotate x="1" angle="90"/>
            <translate y="1.6"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="4, 3.6, 3"/>
        </emitter>
    </shape>
</scene>
