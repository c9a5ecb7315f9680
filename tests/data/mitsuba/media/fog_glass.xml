<!-- The camera inside fog: a null-bounded cube of thin homogeneous fog (isotropic) holds the camera,
     a diffuse floor, a small area light, a point light and a smooth glass sphere whose interior is a
     dense chromatic HG medium (exterior: the fog); a dim constant environment outside. volpath,
     max_depth 8. Rendered by both renderers: scripts/make_media_references.py (Mitsuba 3) and
     tests/test_volpath.py (hybridgi.load_file). -->
<scene version="3.0.0">
    <integrator type="volpath">
        <integer name="max_depth" value="8"/>
    </integrator>

    <medium type="homogeneous" id="fog">
        <rgb name="sigma_t" value="0.2, 0.2, 0.2"/>
        <rgb name="albedo" value="0.8, 0.8, 0.8"/>
        <phase type="isotropic"/>
    </medium>

    <medium type="homogeneous" id="dense">
        <rgb name="sigma_t" value="0.25, 0.5, 1.0"/>
        <rgb name="albedo" value="0.9, 0.9, 0.9"/>
        <float name="scale" value="4"/>
        <phase type="hg">
            <float name="g" value="0.3"/>
        </phase>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 1.2, 3.6" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
        <ref id="fog"/>
        <sampler type="independent">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="48"/>
            <integer name="height" value="48"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <shape type="cube" id="fog-box">
        <transform name="to_world">
            <scale value="5"/>
            <translate y="1"/>
        </transform>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <shape type="sphere" id="glass">
        <point name="center" x="0.5" y="0.55" z="0"/>
        <float name="radius" value="0.55"/>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
        <ref name="interior" id="dense"/>
        <ref name="exterior" id="fog"/>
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
            <translate x="-0.4" y="2.4" z="0.4"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="12, 12, 12"/>
        </emitter>
    </shape>

    <emitter type="point">
        <point name="position" x="-1.2" y="1.5" z="1.0"/>
        <rgb name="intensity" value="2, 1.6, 1.2"/>
    </emitter>

    <emitter type="constant">
        <rgb name="radiance" value="0.1, 0.1, 0.1"/>
    </emitter>
</scene>
