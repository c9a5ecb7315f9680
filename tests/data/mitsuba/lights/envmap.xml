<!-- A lat-long environment map (env.exr, 32x64, with a bright patch), scaled and rotated. -->
<scene version="3.0.0">
    <include filename="geometry.xml"/>
    <emitter type="envmap">
        <string name="filename" value="env.exr"/>
        <float name="scale" value="0.8"/>
        <transform name="to_world">
            <rotate y="1" angle="60"/>
        </transform>
    </emitter>
</scene>
