<edges>
    <edge id="ring_SE" from="rS" to="rE" priority="2" numLanes="1" speed="8.33" shape="0.00,-20.00 3.90,-19.62 7.65,-18.48 11.11,-16.63 14.14,-14.14 16.63,-11.11 18.48,-7.65 19.62,-3.90 20.00,0.00"/>
    <edge id="in_S" from="oS" to="rS" priority="1" numLanes="1" speed="13.89"/>
    <edge id="out_S" from="rS" to="oS" priority="1" numLanes="1" speed="13.89"/>
    <edge id="ring_EN" from="rE" to="rN" priority="2" numLanes="1" speed="8.33" shape="20.00,0.00 19.62,3.90 18.48,7.65 16.63,11.11 14.14,14.14 11.11,16.63 7.65,18.48 3.90,19.62 0.00,20.00"/>
    <edge id="in_E" from="oE" to="rE" priority="1" numLanes="1" speed="13.89"/>
    <edge id="out_E" from="rE" to="oE" priority="1" numLanes="1" speed="13.89"/>
    <edge id="ring_NW" from="rN" to="rW" priority="2" numLanes="1" speed="8.33" shape="0.00,20.00 -3.90,19.62 -7.65,18.48 -11.11,16.63 -14.14,14.14 -16.63,11.11 -18.48,7.65 -19.62,3.90 -20.00,0.00"/>
    <edge id="in_N" from="oN" to="rN" priority="1" numLanes="1" speed="13.89"/>
    <edge id="out_N" from="rN" to="oN" priority="1" numLanes="1" speed="13.89"/>
    <edge id="ring_WS" from="rW" to="rS" priority="2" numLanes="1" speed="8.33" shape="-20.00,0.00 -19.62,-3.90 -18.48,-7.65 -16.63,-11.11 -14.14,-14.14 -11.11,-16.63 -7.65,-18.48 -3.90,-19.62 -0.00,-20.00"/>
    <edge id="in_W" from="oW" to="rW" priority="1" numLanes="1" speed="13.89"/>
    <edge id="out_W" from="rW" to="oW" priority="1" numLanes="1" speed="13.89"/>
    <roundabout nodes="rS rE rN rW" edges="ring_SE ring_EN ring_NW ring_WS"/>
</edges>
