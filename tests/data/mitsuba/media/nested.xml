<!-- Nested media: a null-bounded box of thin isotropic haze holds a null-bounded sphere of dense, bright HG
     medium (g = 0.5) whose exterior is the haze; the camera looks at the box from outside (vacuum). A diffuse
     floor under the box, a small area light and a point light outside it, a dim constant environment.
     Shadow rays cross both media and three null boundaries. volpath, max_depth 8. Rendered by both renderers:
     scripts/make_media_references.py (Mitsuba 3) and tests/test_volpath_refs.py (hybridgi.load_file). -->
<scene version="3.0.0">
    <default name="inner_scale" value="3.6"/>
    <integrator type="volpath">
        <integer name="max_depth" value="8"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="-0.6, 1.6, 3.6" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="32"/>
            <integer name="height" value="32"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <medium type="homogeneous" id="haze">
        <rgb name="sigma_t" value="0.6, 0.6, 0.6"/>
        <rgb name="albedo" value="0.7, 0.75, 0.8"/>
        <phase type="isotropic"/>
    </medium>

    <medium type="homogeneous" id="core">
        <rgb name="sigma_t" value="0.4, 0.65, 1.0"/>
        <rgb name="albedo" value="0.97, 0.93, 0.88"/>
        <float name="scale" value="$inner_scale"/>
        <phase type="hg">
            <float name="g" value="0.5"/>
        </phase>
    </medium>

    <shape type="cube" id="box">
        <transform name="to_world">
            <scale x="0.8" y="0.6" z="0.8"/>
            <translate y="0.61"/>
        </transform>
        <bsdf type="null"/>
        <ref name="interior" id="haze"/>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="0.1" y="0.6" z="0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="null"/>
        <ref name="interior" id="core"/>
        <ref name="exterior" id="haze"/>
    </shape>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.5, 0.5, 0.5"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="lamp">
        <transform name="to_world">
            <scale value="0.4"/>
            <rotate x="1" angle="90"/>
            <translate x="-0.5" y="2.4" z="0.3"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="12, 12, 12"/>
        </emitter>
    </shape>

    <emitter type="point">
        <point name="position" x="1.4" y="1.8" z="1.2"/>
        <rgb name="intensity" value="3, 2.4, 1.8"/>
    </emitter>

    <emitter type="constant">
        <rgb name="radiance" value="0.1, 0.1, 0.1"/>
    </emitter>
</scene>
