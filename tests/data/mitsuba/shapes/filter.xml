<!-- hybridgi test scene (written for hybridgi, CC0): sharp emitter edges seen at low resolution
     through Mitsuba 3's default reconstruction filter (gaussian, stddev 0.5, radius 2): the
     pixel values along the edges are the filter's profile. -->
<scene version="3.0.0">
    <integrator type="path"><integer name="max_depth" value="1"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="30"/>
        <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm">
            <integer name="width" value="40"/>
            <integer name="height" value="30"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.6" y="0.35"/><rotate z="1" angle="17"/><translate x="-0.3" y="0.1"/></transform>
        <emitter type="area"><rgb name="radiance" value="4, 2, 1"/></emitter>
    </shape>
    <shape type="disk">
        <transform name="to_world"><scale value="0.3"/><translate x="0.6" y="-0.25"/></transform>
        <emitter type="area"><rgb name="radiance" value="1, 3, 5"/></emitter>
    </shape>
</scene>
