<!-- Reproduction of a hybridgi / Mitsuba 3 volpath disagreement (bench/bench_volpath.py, docs/benchmarks.md,
     "Media (volpath)"): the empty Cornell box (smoke_room.xml without its two boxes) with a grey homogeneous
     medium (sigma_t 0.5, albedo 0.9, HG g = 0.4) inside the null cube that is inset from the walls, the
     light above the cube. At 32x32, hybridgi 1024 spp against Mitsuba 3.9.1 llvm_ad_rgb 512 spp (8 chunks
     each), Mitsuba is 3 to 10% darker in every band of 4 rows (z -2.3 to -7; worst in the top rows:
     the ceiling, lit only indirectly), while the light seen through the medium agrees (within 2%).
     Mitsuba is not self-consistent here: with <boolean name="sample_emitters" value="false"/> in the
     medium its image is 2 to 10% brighter (up to 36% in the top rows), and then agrees with hybridgi's
     volpath and BDPT, which agree with each other within 1%: Mitsuba's medium NEE is biased here
     (docs/media.md, "Mitsuba references"; the test scene nullbox_room.xml). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="256"/>
    <default name="height" value="256"/>
    <integrator type="volpath">
        <integer name="max_depth" value="8"/>
        <integer name="rr_depth" value="5"/>
    </integrator>

    <medium type="homogeneous" id="smoke">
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
