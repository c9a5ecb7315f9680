<!-- A heterogeneous grid: Mitsuba's own test grids sigmat.vol (16^3 sigma_t, 0..5) and albedo.vol (16^3 RGB)
     fill a null-bounded cube (the unit cube of the grids placed by to_world, Mitsuba's gridvolume default
     use_grid_bbox false), HG g = 0.4, on a diffuse floor, lit by a small area light, a point light and a
     constant environment. volpath, max_depth 6. Rendered by both renderers: scripts/make_media_references.py
     (Mitsuba 3) and tests/test_volpath_refs.py (hybridgi.load_file). -->
<scene version="3.0.0">
    <default name="scale" value="1.2"/>
    <integrator type="volpath">
        <integer name="max_depth" value="6"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="1.2, 1.7, 3.2" target="0, 0.5, 0" up="0, 1, 0"/>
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

    <medium type="heterogeneous" id="smoke">
        <volume name="sigma_t" type="gridvolume">
            <string name="filename" value="sigmat.vol"/>
            <transform name="to_world">
                <translate x="-0.5" y="0.02" z="-0.5"/>
            </transform>
        </volume>
        <volume name="albedo" type="gridvolume">
            <string name="filename" value="albedo.vol"/>
            <transform name="to_world">
                <translate x="-0.5" y="0.02" z="-0.5"/>
            </transform>
        </volume>
        <float name="scale" value="$scale"/>
        <phase type="hg">
            <float name="g" value="0.4"/>
        </phase>
    </medium>

    <shape type="cube" id="box">
        <transform name="to_world">
            <scale value="0.5"/>
            <translate y="0.52"/>
        </transform>
        <bsdf type="null"/>
        <ref name="interior" id="smoke"/>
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

    <emitter type="constant">
        <rgb name="radiance" value="0.4, 0.45, 0.5"/>
    </emitter>

    <emitter type="point">
        <point name="position" x="1.4" y="1.8" z="1.2"/>
        <rgb name="intensity" value="2, 1.6, 1.2"/>
    </emitter>
</scene>
