<!-- hybridgi test scene (written for hybridgi, CC0): every analytic shape Mitsuba 3 and hybridgi
     share (rectangle, sphere, disk, cylinder), as geometry and as area lights (a sphere lit by cone
     sampling, a disk lit by area sampling), rendered by both renderers from this file. -->
<scene version="3.0.0">
    <integrator type="path">
        <integer name="max_depth" value="6"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, -6.5, 2.6" target="0, 0, 0.9" up="0, 0, 1"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="96"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.75, 0.2, 0.15"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.2, 0.6, 0.25"/></bsdf>
    <bsdf type="conductor" id="gold">
        <rgb name="eta" value="0.2, 0.92, 1.1"/>
        <rgb name="k" value="3.9, 2.45, 2.14"/>
    </bsdf>

    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale x="4" y="4"/></transform>
        <ref id="grey"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale x="4" y="2.5"/><rotate x="1" angle="90"/><translate y="2.5" z="2.5"/></transform>
        <ref id="grey"/>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="-1.1" y="0.3" z="0.8"/>
        <float name="radius" value="0.8"/>
        <ref id="red"/>
    </shape>
    <shape type="sphere" id="mirror-ball">
        <point name="center" x="0.35" y="-0.9" z="0.45"/>
        <float name="radius" value="0.45"/>
        <ref id="gold"/>
    </shape>
    <shape type="cylinder" id="pillar">
        <point name="p0" x="1.3" y="0.6" z="0"/>
        <point name="p1" x="1.5" y="0.7" z="1.7"/>
        <float name="radius" value="0.35"/>
        <ref id="green"/>
    </shape>
    <shape type="disk" id="plate">
        <transform name="to_world"><scale value="0.55"/><rotate x="1" angle="-75"/><translate x="0.2" y="1.2" z="0.56"/></transform>
        <ref id="grey"/>
    </shape>
    <shape type="sphere" id="lamp">
        <point name="center" x="-0.4" y="-1.2" z="3.2"/>
        <float name="radius" value="0.25"/>
        <emitter type="area"><rgb name="radiance" value="40, 36, 30"/></emitter>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    </shape>
    <shape type="disk" id="panel">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="150"/><translate x="2.2" y="-0.5" z="2.6"/></transform>
        <emitter type="area"><rgb name="radiance" value="6, 9, 14"/></emitter>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    </shape>
</scene>
