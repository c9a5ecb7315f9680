<!-- Hosek-Wilkie sky and limb-darkened sun; local +z (the zenith) rotated to world +y. -->
<scene version="3.0.0">
    <include filename="geometry.xml"/>
    <emitter type="sunsky">
        <vector name="sun_direction" x="0.5" y="0.7" z="0.3"/>
        <float name="turbidity" value="3.5"/>
        <rgb name="albedo" value="0.2, 0.25, 0.3"/>
        <boolean name="complex_sun" value="true"/>
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
        </transform>
    </emitter>
</scene>
