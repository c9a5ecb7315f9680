<!-- Cornell box with a grey homogeneous HG medium in a null cube inset from the walls, the light above the
     cube (bench/scenes/media/repro_nullbox_cbox.xml at 32x32). Mitsuba 3.9.1's volpath with next-event
     estimation from medium vertices renders this 5 to 24% darker than both hybridgi's volpath and its BDPT,
     which agree with each other within 1%; with sample_emitters false (medium vertices found by phase
     sampling only) Mitsuba agrees with both. So the reference is made without medium NEE
     (tests/test_volpath_refs.py, docs/media.md "Mitsuba references"). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="32"/>
    <default name="height" value="32"/>
    <integrator type="volpath">
        <integer name="max_depth" value="8"/>
        <integer name="rr_depth" value="5"/>
    </integrator>

    <medium type="homogeneous" id="smoke">
        <boolean name="sample_emitters" value="false"/>
        <rgb name="sigma_t" value="0.5, 0.5, 0.5"/>
        <rgb name="albedo" value="0.9, 0.9, 0.9"/>
        <phase type="hg">
            <float name="g" value="0.4"/>
        </phase>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="39.3077"/>
        <string name="fov_axis" value="smaller"/>
        <transform name="to_world">
            <lookat origin="0, 0, 3.9" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf id="white" type="diffuse">
        <rgb name="reflectance" value="0.885809, 0.698859, 0.666422"/>
    </bsdf>
    <bsdf id="green" type="diffuse">
        <rgb name="reflectance" value="0.105421, 0.37798, 0.076425"/>
    </bsdf>
    <bsdf id="red" type="diffuse">
        <rgb name="reflectance" value="0.570068, 0.0430135, 0.0443706"/>
    </bsdf>
    <bsdf id="smoke-boundary" type="null"/>

    <shape type="rectangle" id="light">
        <transform name="to_world">
            <scale x="0.23" y="0.19" z="0.19"/>
            <rotate x="1" y="0" z="0" angle="90"/>
            <translate x="0" y="0.99" z="0.01"/>
        </transform>
        <ref id="white"/>
        <emitter type="area">
            <rgb name="radiance" value="18.387, 13.9873, 6.75357"/>
        </emitter>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" y="0" z="0" angle="-90"/>
            <translate x="0" y="-1" z="0"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world">
            <rotate x="1" y="0" z="0" angle="90"/>
            <translate x="0" y="1" z="0"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world">
            <translate x="0" y="0" z="-1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="green-wall">
        <transform name="to_world">
            <rotate x="0" y="1" z="0" angle="-90"/>
            <translate x="1" y="0" z="0"/>
        </transform>
        <ref id="green"/>
    </shape>
    <shape type="rectangle" id="red-wall">
        <transform name="to_world">
            <rotate x="0" y="1" z="0" angle="90"/>
            <translate x="-1" y="0" z="0"/>
        </transform>
        <ref id="red"/>
    </shape>
    <shape type="cube" id="smoke-box">
        <transform name="to_world">
            <scale x="0.96" y="0.955" z="0.96"/>
            <translate x="0" y="-0.04" z="0"/>
        </transform>
        <ref id="smoke-boundary"/>
        <ref name="interior" id="smoke"/>
    </shape>
</scene>
