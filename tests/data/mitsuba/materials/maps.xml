<!-- Thin glass, bump, normal and mask: small box thindielectric (int_ior 1.5); back wall bumpmap (../../textures/height.png, raw, scale 0.12, Mitsuba's defaults flip_invalid_normals and use_shadowing_function) over diffuse; floor normalmap (../../textures/normal.png, raw, use_shadowing_function false) over roughplastic (ggx, alpha 0.1); a masked rectangle in front of the large box (mask with a checkerboard opacity, color0 1, color1 0, to_uv scale 3) over diffuse red; large box stock white. max_depth -1 because Mitsuba's path integrator counts a pass through a mask as a bounce (and its shadow rays do not pass masks: the light through the holes comes by BSDF sampling only), so only unbounded paths agree.
     Mitsuba's mi.cornell_box() (same to_world transforms, written in document order:
     M = op_n ... op_1, i.e. T().translate(t).rotate(r).scale(s) becomes scale, rotate, translate),
     96x96 hdrfilm with a box rfilter, path tracer with max_depth -1.
     The small box is lifted by 0.001 in y (see rough_blend.xml).
     Rendered by both renderers: scripts/make_xml_material_references.py (Mitsuba 3) and
     tests/test_xml_materials_mitsuba.py (hybridgi.load_file). -->
<scene version="3.0.0">
    <integrator type="path">
        <integer name="max_depth" value="-1"/>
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
    <bsdf type="thindielectric" id="thin-glass">
        <float name="int_ior" value="1.5"/>
    </bsdf>
    <bsdf type="bumpmap" id="bumpy">
        <texture type="bitmap" name="arbitrary">
            <string name="filename" value="../../textures/height.png"/>
            <boolean name="raw" value="true"/>
        </texture>
        <float name="scale" value="0.12"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.885809, 0.698859, 0.666422"/>
        </bsdf>
    </bsdf>
    <bsdf type="normalmap" id="wavy">
        <texture type="bitmap" name="normalmap">
            <string name="filename" value="../../textures/normal.png"/>
            <boolean name="raw" value="true"/>
        </texture>
        <boolean name="use_shadowing_function" value="false"/>
        <bsdf type="roughplastic">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.1"/>
            <rgb name="diffuse_reflectance" value="0.6, 0.55, 0.5"/>
        </bsdf>
    </bsdf>
    <bsdf type="mask" id="cutout">
        <texture type="checkerboard" name="opacity">
            <rgb name="color0" value="1"/>
            <rgb name="color1" value="0"/>
            <transform name="to_uv">
                <scale x="3" y="3"/>
            </transform>
        </texture>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.1, 0.1"/>
        </bsdf>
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
        <ref id="wavy"/>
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
        <ref id="bumpy"/>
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
        <ref id="thin-glass"/>
    </shape>
    <shape type="cube" id="large-box">
        <transform name="to_world">
            <scale value="0.3, 0.61, 0.3"/>
            <rotate y="1" angle="18.25"/>
            <translate value="-0.33, -0.4, -0.28"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="screen">
        <transform name="to_world">
            <scale value="0.35, 0.45, 1"/>
            <rotate y="1" angle="18.25"/>
            <translate value="-0.33, -0.5, 0.3"/>
        </transform>
        <ref id="cutout"/>
    </shape>
</scene>
