<?xml version="1.0" encoding="UTF-8"?>
<!-- Hand-written test fixture (a SUMO net file; named without .net.xml so no tracked file
     looks like built OSM data): three edges in a straight line, a (10 m/s), b (20 m/s), c (10 m/s), with
     10 m junction crossings, a traffic light between b and c; no
     projection. -->
<net version="1.20">
    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,1020.00,0.00" origBoundary="0,0,1020,0" projParameter="!"/>
    <edge id=":J1_0" function="internal">
        <lane id=":J1_0_0" index="0" speed="10.00" length="10.00" shape="300.00,0.00 310.00,0.00"/>
    </edge>
    <edge id=":J2_0" function="internal">
        <lane id=":J2_0_0" index="0" speed="5.00" length="10.00" shape="610.00,0.00 620.00,0.00"/>
    </edge>
    <edge id="a" from="J0" to="J1">
        <lane id="a_0" index="0" speed="10.00" length="300.00" shape="0.00,0.00 300.00,0.00"/>
    </edge>
    <edge id="b" from="J1" to="J2">
        <lane id="b_0" index="0" speed="20.00" length="300.00" shape="310.00,0.00 610.00,0.00"/>
    </edge>
    <edge id="c" from="J2" to="J3">
        <lane id="c_0" index="0" speed="10.00" length="400.00" shape="620.00,0.00 1020.00,0.00"/>
    </edge>
    <junction id="J0" type="dead_end" x="0.00" y="0.00"/>
    <junction id="J1" type="priority" x="305.00" y="0.00"/>
    <junction id="J2" type="priority" x="615.00" y="0.00"/>
    <junction id="J3" type="dead_end" x="1020.00" y="0.00"/>
    <connection from="a" to="b" fromLane="0" toLane="0" via=":J1_0_0" dir="s" state="M"/>
    <tlLogic id="J2" type="static" programID="0" offset="0">
        <phase duration="30" state="G"/>
        <phase duration="30" state="r"/>
    </tlLogic>
    <connection from="b" to="c" fromLane="0" toLane="0" via=":J2_0_0" tl="J2" linkIndex="0" dir="s" state="O"/>
</net>
