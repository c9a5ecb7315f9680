<!-- A spot light: cutoff 30 degrees, full intensity inside 18 degrees, aimed by lookat. -->
<scene version="3.0.0">
    <include filename="geometry.xml"/>
    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="1.6, 2.6, 1.4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <float name="cutoff_angle" value="30"/>
        <float name="beam_width" value="18"/>
        <rgb name="intensity" value="30, 30, 26"/>
    </emitter>
</scene>
