<!-- A constant environment (radiance). -->
<scene version="3.0.0">
    <include filename="geometry.xml"/>
    <emitter type="constant">
        <rgb name="radiance" value="0.5, 0.7, 1.0"/>
    </emitter>
</scene>
