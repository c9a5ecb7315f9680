<!-- An isotropic point light (intensity, W/sr). -->
<scene version="3.0.0">
    <include filename="geometry.xml"/>
    <emitter type="point">
        <point name="position" x="-1.2" y="2.0" z="1.3"/>
        <rgb name="intensity" value="8, 7, 5"/>
    </emitter>
</scene>
