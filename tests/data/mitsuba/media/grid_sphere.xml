<!-- hg_sphere.xml with a heterogeneous medium: an 8^3 sigma_t grid (smoke8.vol, a noisy ball) and an RGB albedo grid
     (albedo8.vol), both generated for this test (scripts/make_media_references.py, option grids) and placed by to_world
     (Mitsuba's gridvolume ignores a file's box unless use_grid_bbox); the sphere (null boundary) encloses it.
     Originally: a sphere of homogeneous, chromatic Henyey-Greenstein medium (g = 0.5) behind a null boundary,
     on a diffuse floor, lit by a small area light (MIS of phase sampling and NEE), a point light
     (NEE only) and a constant environment (seen through the sphere: its transmittance). volpath, max_depth 8. Rendered by both renderers: scripts/make_media_references.py
     (Mitsuba 3) and tests/test_volpath.py (hybridgi.load_file). -->
<scene version="3.0.0">
    <default name="scale" value="1.5"/>
    <integrator type="volpath">
        <integer name="max_depth" value="8"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 3.6" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="48"/>
            <integer name="height" value="48"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <medium type="heterogeneous" id="fog">
        <volume name="sigma_t" type="gridvolume">
            <string name="filename" value="smoke8.vol"/>
            <transform name="to_world">
                <scale value="1.2"/>
                <translate x="-0.6" y="0" z="-0.6"/>
            </transform>
        </volume>
        <volume name="albedo" type="gridvolume">
            <string name="filename" value="albedo8.vol"/>
            <transform name="to_world">
                <scale value="1.2"/>
                <translate x="-0.6" y="0" z="-0.6"/>
            </transform>
        </volume>
        <float name="scale" value="$scale"/>
        <phase type="hg">
            <float name="g" value="0.5"/>
        </phase>
    </medium>

    <shape type="sphere" id="ball">
        <point name="center" x="0" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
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
