<!-- Generated from src/hybridgi/scenes/aquarium.json by scripts/export_mitsuba_xml.py: edit the JSON and rerun the script.
     Rendered by Mitsuba 3 and by hybridgi.load_file in bench/bench_volpath.py. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="256"/>
    <default name="height" value="256"/>
    <integrator type="volpath">
        <integer name="max_depth" value="16"/>
        <integer name="rr_depth" value="5"/>
    </integrator>

    <medium type="homogeneous" id="water">
        <rgb name="sigma_t" value="0.9, 0.45, 0.35"/>
        <rgb name="albedo" value="0.25, 0.55, 0.7"/>
        <float name="scale" value="1"/>
        <phase type="hg">
            <float name="g" value="0.6"/>
        </phase>
    </medium>

    <sensor type="perspective">
        <float name="fov" value="39.3077"/>
        <string name="fov_axis" value="smaller"/>
        <transform name="to_world">
            <lookat origin="0, 0.05, 2.4" target="0, -0.22, -0.15" up="0, 1, 0"/>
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

    <bsdf id="wall" type="diffuse">
        <rgb name="reflectance" value="0.78, 0.76, 0.72"/>
    </bsdf>
    <bsdf id="left" type="diffuse">
        <rgb name="reflectance" value="0.62, 0.33, 0.12"/>
    </bsdf>
    <bsdf id="right" type="diffuse">
        <rgb name="reflectance" value="0.25, 0.4, 0.55"/>
    </bsdf>
    <bsdf id="wood" type="diffuse">
        <rgb name="reflectance" value="0.42, 0.25, 0.12"/>
    </bsdf>
    <bsdf id="glass" type="dielectric">
        <float name="int_ior" value="1.5"/>
        <float name="ext_ior" value="1"/>
    </bsdf>
    <bsdf id="water-in-glass" type="dielectric">
        <float name="int_ior" value="0.8866667"/>
        <float name="ext_ior" value="1"/>
    </bsdf>
    <bsdf id="red-paint" type="diffuse">
        <rgb name="reflectance" value="0.8, 0.12, 0.05"/>
    </bsdf>
    <bsdf id="hide" type="diffuse">
        <rgb name="reflectance" value="0.85, 0.8, 0.7"/>
    </bsdf>

    <shape type="rectangle" id="light">
        <transform name="to_world">
            <scale x="0.5" y="0.4" z="1"/>
            <rotate x="1" y="0" z="0" angle="90"/>
            <translate x="0" y="0.99" z="-0.1"/>
        </transform>
        <ref id="wall"/>
        <emitter type="area">
            <rgb name="radiance" value="5.6, 5.2, 4.6"/>
        </emitter>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" y="0" z="0" angle="-90"/>
            <translate x="0" y="-1" z="0"/>
        </transform>
        <ref id="wall"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world">
            <rotate x="1" y="0" z="0" angle="90"/>
            <translate x="0" y="1" z="0"/>
        </transform>
        <ref id="wall"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world">
            <translate x="0" y="0" z="-1"/>
        </transform>
        <ref id="wall"/>
    </shape>
    <shape type="rectangle" id="right-wall">
        <transform name="to_world">
            <rotate x="0" y="1" z="0" angle="-90"/>
            <translate x="1" y="0" z="0"/>
        </transform>
        <ref id="right"/>
    </shape>
    <shape type="rectangle" id="left-wall">
        <transform name="to_world">
            <rotate x="0" y="1" z="0" angle="90"/>
            <translate x="-1" y="0" z="0"/>
        </transform>
        <ref id="left"/>
    </shape>
    <shape type="cube" id="table-top">
        <transform name="to_world">
            <scale x="0.85" y="0.03" z="0.55"/>
            <translate x="0" y="-0.48" z="-0.15"/>
        </transform>
        <ref id="wood"/>
    </shape>
    <shape type="cube" id="leg-1">
        <transform name="to_world">
            <scale x="0.03" y="0.245" z="0.03"/>
            <translate x="0.78" y="-0.755" z="0.33"/>
        </transform>
        <ref id="wood"/>
    </shape>
    <shape type="cube" id="leg-2">
        <transform name="to_world">
            <scale x="0.03" y="0.245" z="0.03"/>
            <translate x="-0.78" y="-0.755" z="0.33"/>
        </transform>
        <ref id="wood"/>
    </shape>
    <shape type="cube" id="leg-3">
        <transform name="to_world">
            <scale x="0.03" y="0.245" z="0.03"/>
            <translate x="0.78" y="-0.755" z="-0.63"/>
        </transform>
        <ref id="wood"/>
    </shape>
    <shape type="cube" id="leg-4">
        <transform name="to_world">
            <scale x="0.03" y="0.245" z="0.03"/>
            <translate x="-0.78" y="-0.755" z="-0.63"/>
        </transform>
        <ref id="wood"/>
    </shape>
    <shape type="cube" id="tank-glass">
        <transform name="to_world">
            <scale x="0.6" y="0.3" z="0.33"/>
            <translate x="0" y="-0.149" z="-0.15"/>
        </transform>
        <ref id="glass"/>
    </shape>
    <shape type="cube" id="tank-water">
        <transform name="to_world">
            <scale x="0.58" y="0.28" z="0.31"/>
            <translate x="0" y="-0.149" z="-0.15"/>
        </transform>
        <ref id="water-in-glass"/>
        <ref name="interior" id="water"/>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" value="0.3, -0.29, -0.1"/>
        <float name="radius" value="0.12"/>
        <ref id="red-paint"/>
    </shape>
    <shape type="obj" id="cow">
        <string name="filename" value="../../../src/hybridgi/scenes/spot.obj"/>
        <transform name="to_world">
            <scale x="0.22" y="0.22" z="0.22"/>
            <rotate x="0" y="1" z="0" angle="-30"/>
            <translate x="-0.25" y="-0.262" z="-0.15"/>
        </transform>
        <ref id="hide"/>
    </shape>
</scene>
