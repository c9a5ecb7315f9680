<!-- Textured rough plastics (issue #16): back wall roughplastic (ggx, alpha 0.25) with a bitmap diffuse_reflectance
     (../../textures/patches.png, sRGB, bilinear, repeat), large box roughplastic (beckmann, alpha 0.15, int_ior 1.6,
     nonlinear, diffuse_reflectance 0.3, 0.5, 0.7) with a bitmap specular_reflectance (the same file, raw), small box
     roughplastic (ggx, alpha 0.3) with a bitmap diffuse_reflectance and a constant specular_reflectance 0.7.
     Mitsuba's mi.cornell_box() (same to_world transforms, written in document order:
     M = op_n ... op_1, i.e. T().translate(t).rotate(r).scale(s) becomes scale, rotate, translate),
     96x96 hdrfilm with a box rfilter, path tracer with max_depth 8.
     The small box is lifted by 0.001 in y (see rough_blend.xml).
     Rendered by both renderers: scripts/make_xml_material_references.py (Mitsuba 3) and
     tests/test_xml_materials_mitsuba.py (hybridgi.load_file). -->
<scene version="3.0.0">
    <integrator type="path">
        <integer name="max_depth" value="8"/>
    </integrator>

    <sensor type="perspective">
        <string name="fov_axis" value="smaller"/>
        <float name="near_clip" value="0.001"/>
        <float name="far_clip" value="100"/>
        <float name="focus_distance" value="1000"/>
        <float name="fov" value="39.3077"/>
        <transform name="to_world">
            <lookat origin="0, 0, 3.9" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="96"/>
            <integer name="height" value="96"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="white">
        <rgb name="reflectance" value="0.885809, 0.698859, 0.666422"/>
    </bsdf>
    <bsdf type="diffuse" id="green">
        <rgb name="reflectance" value="0.105421, 0.37798, 0.076425"/>
    </bsdf>
    <bsdf type="diffuse" id="red">
        <rgb name="reflectance" value="0.570068, 0.0430135, 0.0443706"/>
    </bsdf>

    <bsdf type="roughplastic" id="patches-plastic">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.25"/>
        <texture type="bitmap" name="diffuse_reflectance">
            <string name="filename" value="../../textures/patches.png"/>
        </texture>
    </bsdf>
    <bsdf type="roughplastic" id="coated">
        <string name="distribution" value="beckmann"/>
        <float name="alpha" value="0.15"/>
        <float name="int_ior" value="1.6"/>
        <boolean name="nonlinear" value="true"/>
        <rgb name="diffuse_reflectance" value="0.3, 0.5, 0.7"/>
        <texture type="bitmap" name="specular_reflectance">
            <string name="filename" value="../../textures/patches.png"/>
            <boolean name="raw" value="true"/>
        </texture>
    </bsdf>
    <bsdf type="roughplastic" id="small-plastic">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.3"/>
        <texture type="bitmap" name="diffuse_reflectance">
            <string name="filename" value="../../textures/patches.png"/>
        </texture>
        <rgb name="specular_reflectance" value="0.7"/>
    </bsdf>

    <shape type="rectangle" id="light">
        <transform name="to_world">
            <scale value="0.23, 0.19, 0.19"/>
            <rotate x="1" angle="90"/>
            <translate value="0, 0.99, 0.01"/>
        </transform>
        <ref id="white"/>
        <emitter type="area">
            <rgb name="radiance" value="18.387, 13.9873, 6.75357"/>
        </emitter>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <translate value="0, -1, 0"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <translate value="0, 1, 0"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world">
            <translate value="0, 0, -1"/>
        </transform>
        <ref id="patches-plastic"/>
    </shape>
    <shape type="rectangle" id="green-wall">
        <transform name="to_world">
            <rotate y="1" angle="-90"/>
            <translate value="1, 0, 0"/>
        </transform>
        <ref id="green"/>
    </shape>
    <shape type="rectangle" id="red-wall">
        <transform name="to_world">
            <rotate y="1" angle="90"/>
            <translate value="-1, 0, 0"/>
        </transform>
        <ref id="red"/>
    </shape>
    <shape type="cube" id="small-box">
        <transform name="to_world">
            <scale value="0.3"/>
            <rotate y="1" angle="-17"/>
            <translate value="0.335, -0.7, 0.38"/>
            <translate value="0, 0.001, 0"/>  <!-- the lift -->
        </transform>
        <ref id="small-plastic"/>
    </shape>
    <shape type="cube" id="large-box">
        <transform name="to_world">
            <scale value="0.3, 0.61, 0.3"/>
            <rotate y="1" angle="18.25"/>
            <translate value="-0.33, -0.4, -0.28"/>
        </transform>
        <ref id="coated"/>
    </shape>
</scene>
