<?xml version="1.0" encoding="utf-8"?>
<!-- A small Mitsuba 3 scene with its own sensor and integrator, for
     tests/test_xml_scene.py: a floor, two spheres and a square area light,
     a point light and a mesh loaded by relative path. The test replaces the
     sensor with our camera. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>

    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world">
            <lookat origin="4, 3, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="32"/>
            <integer name="height" value="24"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="grey">
        <rgb name="reflectance" value="0.5, 0.5, 0.5"/>
    </bsdf>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="2"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="grey"/>
    </shape>

    <shape type="sphere" id="left_ball">
        <point name="center" x="-0.6" y="0.4" z="0"/>
        <float name="radius" value="0.4"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.2, 0.2"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="0.6" y="0.3" z="0.2"/>
        <float name="radius" value="0.3"/>
        <ref id="grey"/>
    </shape>

    <shape type="rectangle" id="lamp">
        <transform name="to_world">
            <scale value="0.3"/>
            <rotate x="1" angle="90"/>
            <translate y="1.8"/>
        </transform>
        <bsdf type="diffuse"/>
        <emitter type="area">
            <rgb name="radiance" value="20, 20, 20"/>
        </emitter>
    </shape>

    <!-- behind the test's camera: only checks that a relative path resolves -->
    <shape type="obj" id="hidden_mesh">
        <string name="filename" value="tetra.obj"/>
        <transform name="to_world">
            <translate z="8"/>
        </transform>
        <ref id="grey"/>
    </shape>

    <emitter type="point">
        <point name="position" x="0" y="2.5" z="2"/>
        <rgb name="intensity" value="2, 2, 2"/>
    </emitter>
</scene>
