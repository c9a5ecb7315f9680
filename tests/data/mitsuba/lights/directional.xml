<!-- A directional light (irradiance, W/m^2) along 'direction'. -->
<scene version="3.0.0">
    <include filename="geometry.xml"/>
    <emitter type="directional">
        <vector name="direction" x="-0.4" y="-1" z="-0.3"/>
        <rgb name="irradiance" value="2, 1.9, 1.6"/>
    </emitter>
</scene>
