<!-- An absorbing-only medium under a spot light: a null-bounded box of chromatic, purely absorbing
     homogeneous medium (albedo 0) floats above a diffuse floor; the spot light shines through it, so the
     floor shows its coloured shadow (transmittance on shadow rays) and the camera sees the lit floor through
     it (free flight with spectral MIS). No other light. volpath, max_depth 4. Rendered by both renderers:
     scripts/make_media_references.py (Mitsuba 3) and tests/test_volpath_refs.py (hybridgi.load_file). -->
<scene version="3.0.0">
    <default name="sigma_scale" value="2"/>
    <integrator type="volpath">
        <integer name="max_depth" value="4"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 2.2, 3.6" target="0, 0.35, 0" up="0, 1, 0"/>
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

    <medium type="homogeneous" id="ink">
        <rgb name="sigma_t" value="0.25, 0.5, 1.0"/>
        <rgb name="albedo" value="0, 0, 0"/>
        <float name="scale" value="$sigma_scale"/>
    </medium>

    <shape type="cube" id="slab">
        <transform name="to_world">
            <scale x="0.6" y="0.3" z="0.5"/>
            <rotate y="1" angle="25"/>
            <translate y="0.75"/>
        </transform>
        <bsdf type="null"/>
        <ref name="interior" id="ink"/>
    </shape>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.6"/>
        </bsdf>
    </shape>

    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="0.5, 3.2, 0.6" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <float name="cutoff_angle" value="32"/>
        <float name="beam_width" value="22"/>
        <rgb name="intensity" value="40, 40, 40"/>
    </emitter>
</scene>
